"""Typed configuration: one dataclass per TOML section, every field documented.

A config file is TOML whose tables are the sections below. Unknown sections or keys, wrong
types and impossible values are rejected with a `ConfigError` naming `section.key`, before
anything starts. The resolved config is written to each run directory (`to_toml`), so a run
explains itself and can be resumed or re-evaluated from that file alone.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Iterable, Sequence, get_origin, get_type_hints


class ConfigError(ValueError):
    """A config value is missing, unknown, of the wrong type, or out of range. `key` ('section.key')
    and `expected` ('a value in [1, 1024]') are set where one key's value is the problem, so that a
    command-line flag that set it can be named instead of the config file."""

    def __init__(self, message: str, key: str = "", expected: str = ""):
        super().__init__(message)
        self.key, self.expected = key, expected


def doc(text: str, default: Any) -> Any:
    """A dataclass field with a one-line docstring kept in its metadata (a list default: a fresh copy each)."""
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata={"doc": text})
    return field(default=default, metadata={"doc": text})


@dataclass
class ScenarioConfig:
    kind: str = doc("'paper': the generated 4-arm intersection; 'files': a user's SUMO network", "paper")
    arrival_rate: float = doc("paper: probability that each of the 4 directions inserts a vehicle each second", 0.1)
    episode_seconds: int = doc("simulated seconds per episode (vehicles are inserted during all of it); set (not 1000), it also wins over a sumocfg's <end>", 1000)
    arm_length: float = doc("paper: length of each approach and exit road in metres", 200.0)
    speed_limit: float = doc("paper: lane speed limit in m/s", 13.89)
    demand: str = doc("paper: 'symmetric' (all four directions at arrival_rate), or 'ns_only' / 'ew_only' (trivially learnable: traffic on one axis only)", "symmetric")
    net_file: str = doc("files: path to the .net.xml (relative paths resolve against the config file)", "")
    route_file: str = doc("files: path to the .rou.xml (comma-separated for several)", "")
    sumocfg: str = doc("files: a .sumocfg holding net-file and route-files (alternative to net_file/route_file)", "")
    tls_id: str = doc("files: id of the one traffic light to control; '' picks the only one (or see tls_ids)", "")
    tls_ids: str = doc("files: the traffic lights to control: 'all', or ids separated by commas ('' : tls_id); the others keep their programs", "")
    begin: float = doc("first simulated second of an episode (a time of day: 28800 = 8:00); -1: the sumocfg's <begin>, else 0", -1.0)
    end: float = doc("last simulated second of an episode; -1: begin + episode_seconds if that is set (not 1000), else the sumocfg's <end> if at most 24 h after begin, else begin + episode_seconds (docs/design.md, Time window)", -1.0)
    skip_unroutable: bool = doc("files: drop the trips/flows/vehicles that cannot be routed for their vehicle class (a logged warning says how many; the scenario then uses a filtered copy of the route file) instead of refusing the route file", False)
    sumo_args: list[str] = doc("more SUMO options for every episode, as on SUMO's command line (sumo-rl's additional_sumo_cmd): [\"--collision.action\", \"warn\", \"--scale\", \"1.5\"]; a string is split at spaces. Options SUMO does not know, the ones dist_tlc sets itself (seed, step length, logs, begin/end, time-to-teleport: env.time_to_teleport) and outputs (dist-tlc evaluate --tripinfo DIR) are refused; one given in the sumocfg too is taken from here (docs/design.md, 'A sumocfg's other options')", [])

    def validate(self) -> None:
        _choice("scenario.kind", self.kind, ("paper", "files"))
        _choice("scenario.demand", self.demand, ("symmetric", "ns_only", "ew_only"))
        _range("scenario.arrival_rate", self.arrival_rate, 0.0, 1.0)
        _positive("scenario.episode_seconds", self.episode_seconds)
        _positive("scenario.arm_length", self.arm_length)
        _positive("scenario.speed_limit", self.speed_limit)
        if self.sumo_args and not self.sumo_args[0].startswith("-"):
            raise ConfigError(f"scenario.sumo_args = {self.sumo_args!r}: expected SUMO options as on its command "
                              "line, starting with an option ('--scale', '1.5')", "scenario.sumo_args")
        if self.kind == "files" and not (self.sumocfg or (self.net_file and self.route_file)):
            raise ConfigError("scenario.kind = 'files' needs scenario.sumocfg, or both scenario.net_file "
                              "and scenario.route_file")


@dataclass
class EnvConfig:
    delta_t: int = doc("simulated seconds between two decisions", 5)
    yellow_time: int = doc("seconds of yellow inserted when the green phase changes", 3)
    min_green: int = doc("a green phase is held at least this many seconds before it may change", 5)
    observation: str = doc("'camera': stacked top-down gray frames; 'vector': halting vehicles per incoming lane + one-hot phase", "camera")
    reward: str = doc("'delay_drop' (paper eq. 10: D_{t-1}-D_t), 'queue' (-halting vehicles), 'wait_added' (-waiting seconds added this step), 'pressure' (-|pressure|)", "delay_drop")
    reward_scale: float = doc("the reward is multiplied by this (keeps value targets near unit scale)", 1.0)
    frame_size: int = doc("camera frames are frame_size x frame_size pixels", 128)
    frame_stack: int = doc("number of most recent frames in an observation", 4)
    fov_m: float = doc("camera half-width in metres around the junction centre", 100.0)
    engine: str = doc("how the env runs SUMO: 'libsumo' (in the process, fastest; the first env of a process, "
                      "further ones over TraCI) or 'isolated' (every episode in a fresh `sumo` process of its own "
                      "with address randomisation off, over TraCI: about 2-3x slower per decision, and an episode "
                      "is then a function of its files, config and seed alone, even where SUMO's own decisions "
                      "depend on memory addresses; docs/design.md, 'Same seed, same result')", "libsumo")
    time_to_teleport: int = doc("SUMO --time-to-teleport: seconds a blocked vehicle waits before it is teleported (-1 never)", 300)
    max_green: int = doc("a green with waiting vehicles at another green is ended after this many seconds (0: no limit)", 0)
    all_red: int = doc("seconds of red on every link after each yellow, before the next green (clearance: vehicles "
                       "still inside the junction leave it); SUMO's actuated baseline gets the same (0: none)", 0)
    clearance_hold: int = doc("at most this many more seconds of red on every link after a change's yellow and all_red, "
                              "held a second at a time while a vehicle stands still inside the junction (on its "
                              "internal lanes: a left-turner waiting for a gap): clearance where it is needed, none "
                              "where the junction is empty. The agent and max-pressure get it; SUMO's actuated "
                              "program is fixed and does not (0: none)", 0)
    max_red: int = doc("a green with a halting vehicle on its lanes is shown at the latest this many seconds after it was last shown, overriding the action (0: no limit)", 0)
    max_red_by: str = doc("what max_red protects: 'phase' (a green with a halting vehicle on its lanes, not shown for max_red s, is switched to) or 'lane' (an incoming lane with a halting vehicle, from which no vehicle has crossed the stop line for max_red s and which was not shown its best green then, gets the green serving it best: a 'G' before a 'g'; a lane moving under a permissive green does not count); bounds in PhaseMachine", "phase")
    greens: str = doc("which of a signal program's greens are its actions: 'all', or 'maximal' (a green another one "
                      "dominates is left out: one whose every link the other shows at least as green, 'G' over "
                      "'g', and more; typically the few seconds of a green after some of its movements ended, as "
                      "in joined clusters). The agent, max-pressure and SUMO's actuated program alike get the "
                      "greens kept; a checkpoint is evaluated with its own", "all")
    neighbour_reward_weight: float = doc("each signal's reward adds this weight x the sum of its neighbours' rewards (signals one edge away)", 0.0)
    pending_weight: float = doc("each signal's reward loses this weight x the vehicles waiting to enter the network on its incoming roads (spill-back the reward cannot otherwise see), before reward_scale", 0.0)

    def validate(self) -> None:
        _positive("env.delta_t", self.delta_t)
        _range("env.yellow_time", self.yellow_time, 0, 60)
        _range("env.min_green", self.min_green, 0, 600)
        if self.yellow_time >= self.delta_t:
            raise ConfigError(f"env.yellow_time ({self.yellow_time}) must be shorter than env.delta_t ({self.delta_t}) "
                              "so that a switch still shows some green within the decision step")
        from .env.rewards import REWARDS  # the registries are the one place a name exists
        from .observations import OBSERVATIONS
        _choice("env.observation", self.observation, tuple(OBSERVATIONS))
        _choice("env.reward", self.reward, tuple(REWARDS))
        _positive("env.reward_scale", self.reward_scale)
        _range("env.frame_size", self.frame_size, 36, 1024)
        _range("env.frame_stack", self.frame_stack, 1, 16)
        _positive("env.fov_m", self.fov_m)
        _range("env.max_green", self.max_green, 0, 3600)
        _range("env.max_red", self.max_red, 0, 3600)
        from .env.phases import MAX_RED_BY
        _choice("env.max_red_by", self.max_red_by, MAX_RED_BY)
        from .scenario.programs import GREENS
        _choice("env.greens", self.greens, GREENS)
        _range("env.all_red", self.all_red, 0, 60)
        _range("env.clearance_hold", self.clearance_hold, 0, 60)
        if self.max_green and self.max_green < self.min_green:
            raise ConfigError(f"env.max_green ({self.max_green}) must be 0 or at least env.min_green ({self.min_green})")
        _range("env.neighbour_reward_weight", self.neighbour_reward_weight, 0.0, 10.0)
        _range("env.pending_weight", self.pending_weight, 0.0, 1e6)
        _choice("env.engine", self.engine, ("libsumo", "isolated"))


@dataclass
class ModelConfig:
    dueling: bool = doc("Q head: dueling value/advantage streams (Wang et al. 2016)", False)
    snn_hidden: int = doc("hidden units of the shallow network used with vector observations", 64)
    signal_identity: str = doc("networks with several signals: 'embedding' (one shared network + a learned vector per signal), 'shared' (one network, no identity), 'independent' (one network per signal, IDQN-style)", "embedding")

    def validate(self) -> None:
        _positive("model.snn_hidden", self.snn_hidden)
        _choice("model.signal_identity", self.signal_identity, ("embedding", "shared", "independent"))


@dataclass
class A3CConfig:
    rollout_steps: int = doc("M: decisions per rollout before a gradient is computed and sent", 32)
    gamma: float = doc("discount factor", 0.99)
    lr: float = doc("Adam learning rate of the learner", 1e-5)
    entropy_coef: float = doc("weight of the entropy bonus", 0.01)
    value_coef: float = doc("weight of the value loss", 0.5)
    max_grad_norm: float = doc("gradients are clipped to this global L2 norm by the actor", 40.0)
    max_staleness: int = doc("gradients computed with parameters more than this many versions old are dropped "
                             "(late_gradients = 'drop') or weighted down ('scale')", 8)
    late_gradients: str = doc("a gradient more than max_staleness versions old: 'drop' it (the bound of the paper's "
                              "A3C) or 'scale' it by max_staleness / staleness and apply it (staleness-aware "
                              "asynchronous SGD, Zhang et al. 2016); gradients within max_staleness are applied "
                              "as they are either way, so with few actors the two are the same", "drop")
    staleness_limit: int = doc("late_gradients = 'scale': gradients more than this many versions old are still "
                               "dropped", 256)
    accumulate: int = doc("at most this many gradients that arrive together are applied as one Adam step on "
                          "their mean (1: each on its own, the paper's A3C); many actors then make fewer, "
                          "larger updates and their gradients stay within max_staleness", 1)

    def validate(self) -> None:
        _positive("a3c.rollout_steps", self.rollout_steps)
        _range("a3c.accumulate", self.accumulate, 1, 4096)
        _range("a3c.gamma", self.gamma, 0.0, 1.0)
        _positive("a3c.lr", self.lr)
        _range("a3c.entropy_coef", self.entropy_coef, 0.0, 10.0)
        _range("a3c.value_coef", self.value_coef, 0.0, 100.0)
        _positive("a3c.max_grad_norm", self.max_grad_norm)
        _range("a3c.max_staleness", self.max_staleness, 0, 10**6)
        _choice("a3c.late_gradients", self.late_gradients, ("drop", "scale"))
        _range("a3c.staleness_limit", self.staleness_limit, 0, 10**6)
        if self.late_gradients == "scale":
            if self.max_staleness < 1:
                raise ConfigError("a3c.late_gradients = 'scale' weights a late gradient by max_staleness / staleness: "
                                  "a3c.max_staleness must be at least 1 (it is 0)")
            if self.staleness_limit < self.max_staleness:
                raise ConfigError(f"a3c.staleness_limit ({self.staleness_limit}) is below a3c.max_staleness "
                                  f"({self.max_staleness}): no late gradient would be scaled")


@dataclass
class ApexConfig:
    gamma: float = doc("discount factor", 0.99)
    lr: float = doc("Adam learning rate", 1e-5)
    n_step: int = doc("n of the n-step return (1 reproduces the paper)", 1)
    batch_size: int = doc("minibatch size of a learner update", 32)
    capacity: int = doc("replay capacity in transitions (checked against free memory at start)", 50000)
    prefault: bool = doc("fault in the replay's frame ring at start, in a background thread (Linux: madvise "
                         "MADV_POPULATE_WRITE; elsewhere nothing): its whole memory is resident from the start, and "
                         "while the replay fills each batch no longer waits ~0.6-0.8 ms for fresh pages "
                         "(docs/benchmarks.md). A learner setting: --resume may change it", False)
    min_replay: int = doc("updates start once replay holds this many transitions", 500)
    target_sync_every: int = doc("the target network copies the online network every this many updates", 1000)
    double: bool = doc("double-DQN targets (argmax from the online network)", False)
    priority_alpha: float = doc("prioritisation exponent alpha", 0.6)
    priority_beta: float = doc("initial importance-weight exponent beta, annealed to 1", 0.4)
    beta_anneal_updates: int = doc("updates over which beta goes linearly to 1", 100000)
    eps_base: float = doc("Ape-X epsilon ladder base: eps_i = eps_base^(1 + eps_alpha * i/(N-1))", 0.4)
    eps_alpha: float = doc("Ape-X epsilon ladder exponent", 7.0)
    send_every: int = doc("an actor sends its transitions in batches of this many decisions", 32)
    max_replay_ratio: float = doc("the learner samples at most this many transitions per transition received (0: no cap); caps learner CPU on small machines", 0.0)
    max_grad_norm: float = doc("gradient clipping norm of the learner", 40.0)
    huber: bool = doc("Huber loss on the TD error (squared error if false, as in the paper)", True)
    save_replay: bool = doc("checkpoints also hold the replay contents and priorities", False)
    prefetch: str = doc("a sampler thread draws and assembles the next minibatch while the learner trains on the current one (its priorities then lag the last update or two, as in Ape-X, and a --debug run is no longer bit-for-bit repeatable): 'auto' (only when the learner device is CUDA), 'true' or 'false'. A learner setting: actors need not agree, and --resume may change it", "auto")

    def validate(self) -> None:
        _range("apex.gamma", self.gamma, 0.0, 1.0)
        _positive("apex.lr", self.lr)
        _range("apex.n_step", self.n_step, 1, 100)
        _positive("apex.batch_size", self.batch_size)
        _positive("apex.capacity", self.capacity)
        _range("apex.min_replay", self.min_replay, 1, self.capacity)
        _positive("apex.target_sync_every", self.target_sync_every)
        _range("apex.priority_alpha", self.priority_alpha, 0.0, 1.0)
        _range("apex.priority_beta", self.priority_beta, 0.0, 1.0)
        _positive("apex.beta_anneal_updates", self.beta_anneal_updates)
        _range("apex.eps_base", self.eps_base, 0.0, 1.0)
        _range("apex.eps_alpha", self.eps_alpha, 0.0, 100.0)
        _positive("apex.send_every", self.send_every)
        _range("apex.max_replay_ratio", self.max_replay_ratio, 0.0, 1e6)
        _positive("apex.max_grad_norm", self.max_grad_norm)
        _choice("apex.prefetch", self.prefetch, ("auto", "true", "false"))


@dataclass
class WarmStartConfig:
    teacher: str = doc("start from a baseline: before learning, the shared policy imitates this controller's "
                       "decisions (behaviour cloning; for Ape-X a DQfD-style large-margin loss) and its value "
                       "head learns the teacher's returns. '' (off), a controller spec (max-pressure, actuated, "
                       "fixed-time, ...), or 'best': max-pressure and actuated each run every demonstration seed "
                       "and the one with the lower mean network delay over them teaches (docs/design.md, 'Warm start')", "")
    episodes: int = doc("teacher episodes recorded as demonstrations (on seeds of their own, below train.eval_seed); "
                        "with teacher 'best' each candidate runs these seeds", 2)
    choose_episodes: int = doc("teacher 'best': each candidate runs this many seeds (the demonstration seeds and "
                               "more, those without their frames) and the lower mean network delay over them "
                               "teaches; at most `episodes` counts as the demonstration seeds alone", 0)
    updates: int = doc("supervised minibatch updates on the demonstrations before the first parameters go out", 1500)
    batch_size: int = doc("demonstration samples (signal-decisions) per update", 64)
    lr: float = doc("Adam learning rate of the warm start (the algorithm's own optimizer starts fresh after it)", 5e-4)
    value_weight: float = doc("weight of the value loss: the critic (A3C) or Q(s, teacher's action) (Ape-X) "
                              "regressed on the teacher's discounted return", 0.5)
    margin: float = doc("Ape-X: the large margin l of DQfD's loss max_a[Q(s,a) + l*(a != a_E)] - Q(s,a_E)", 0.8)
    holdout: float = doc("share of the demonstration decisions (the last ones of each episode) kept out of training "
                         "to measure the agreement with the teacher", 0.1)
    keep_weight: float = doc("after the warm start, keep imitating while learning: every keep_every updates the "
                             "learner takes one step of the imitation loss on the demonstrations, weighted this much "
                             "at first and linearly less until keep_updates (0: pure RL from the warm start). It "
                             "holds the policy near the teacher while its reward finds better decisions", 0.0)
    keep_every: int = doc("learner updates between two imitation steps (keep_weight)", 4)
    keep_updates: int = doc("learner updates after which the imitation weight has decayed to 0", 20000)
    keep_rearm: float = doc("re-arm the imitation when an evaluation comes back more than this fraction worse than "
                            "epoch 0's, the warm-started policy's own before any RL (the teacher's level; 0.02: 2%): "
                            "its weight goes back to keep_weight and decays again over keep_updates. RL is left alone "
                            "while it does better than its teacher and pulled back when it swings back above it "
                            "(0: off)", 0.0)
    keep_rearm_evals: int = doc("keep_rearm compares the median of the last this many evaluations after epoch 0 with "
                                "epoch 0's, and waits until there are that many: one evaluation that swings (a "
                                "gridlocked episode, or the epoch-to-epoch noise of a policy at its teacher's level) "
                                "does not re-arm, a drift does (1: each evaluation alone; the default, what configs written "
                                "before it mean)", 1)

    def validate(self) -> None:
        if self.teacher and self.teacher != "best":
            prefix = self.teacher.partition(":")[0]
            if prefix == "checkpoint" or prefix == "random":
                raise ConfigError(f"warm_start.teacher = {self.teacher!r}: a teacher is a baseline controller "
                                  "(max-pressure, actuated, fixed-time, network-program) or 'best'")
        _range("warm_start.episodes", self.episodes, 1, 1000)
        _range("warm_start.choose_episodes", self.choose_episodes, 0, 1000)
        _range("warm_start.updates", self.updates, 0, 10**7)
        _positive("warm_start.batch_size", self.batch_size)
        _positive("warm_start.lr", self.lr)
        _range("warm_start.value_weight", self.value_weight, 0.0, 100.0)
        _range("warm_start.margin", self.margin, 0.0, 100.0)
        _range("warm_start.holdout", self.holdout, 0.0, 0.5)
        _range("warm_start.keep_weight", self.keep_weight, 0.0, 100.0)
        _positive("warm_start.keep_every", self.keep_every)
        _positive("warm_start.keep_updates", self.keep_updates)
        _range("warm_start.keep_rearm", self.keep_rearm, 0.0, 10.0)
        _positive("warm_start.keep_rearm_evals", self.keep_rearm_evals)
        if self.keep_rearm > 0 and self.keep_weight <= 0:
            raise ConfigError(f"warm_start.keep_rearm = {self.keep_rearm} re-arms the imitation weight keep_weight, "
                              "which is 0: set warm_start.keep_weight > 0 (or keep_rearm = 0)")


@dataclass
class TrainConfig:
    algo: str = doc("'a3c' or 'apex'", "a3c")
    workers: int = doc("number of actor processes (each owns one libsumo simulation)", 2)
    seed: int = doc("master seed: actor i trains on scenario seeds derived from (seed, i)", 0)
    max_steps: int = doc("stop after this many decisions summed over all actors (0: no step budget)", 0)
    max_minutes: float = doc("stop after this many wall-clock minutes (0: no time budget)", 0.0)
    eval_every_episodes: int = doc("evaluate the greedy policy after every this many training episodes (0: never)", 10)
    eval_episodes: int = doc("evaluation episodes per evaluation", 5)
    eval_every_epochs: int = doc("evaluate only the epochs that are multiples of this (1: every epoch); the others "
                                 "are recorded as not requested (events.jsonl eval_skipped, why \"not_requested\"; "
                                 "eval.csv gets an eval_every_epochs column when > 1), never as skipped by a busy "
                                 "evaluator. Fixed for a run (not changed on --resume)", 1)
    evaluators: int = doc("evaluator processes of a distributed run: the learner hands each requested epoch to one "
                          "free evaluator (never the same epoch to two), so evaluation keeps up with many actors; "
                          "an epoch is skipped only when all are busy and a newer one ends. Each runs its own "
                          "simulation. --debug always runs one, in-process (a larger value is ignored there)", 1)
    best_metric: str = doc("evaluation figure that picks checkpoints/best.pt: mean_delay (network-wide, counts trips "
                           "still waiting to enter), mean_waiting_time, mean_queue (lower is better) or mean_reward", "mean_delay")
    eval_seed: int = doc("first scenario seed of evaluation; training never uses seeds at or above it", 1_000_000)
    final_eval_wait_seconds: float = doc("at the step or time budget of a distributed run, wait up to this long for "
                                         "the evaluations the evaluators are running then, so that their epochs reach "
                                         "eval.csv and best.pt (later epochs are not waited for); work that arrives "
                                         "meanwhile is past the budget and not applied (0: the budget ends the run at once)", 0.0)
    publish_every: int = doc("the learner publishes parameters every this many updates", 1)
    checkpoint_every: int = doc("the learner checkpoints every this many updates (and at the end)", 500)
    log_every_seconds: float = doc("seconds between progress lines on the terminal", 5.0)
    device: str = doc("learner device: 'auto' (CUDA when available), 'cpu' or 'cuda'", "auto")
    runs_dir: str = doc("parent folder of run directories", "runs")
    plugins: list[str] = doc("Python modules to import before the config is validated, in every process of a run "
                             "(learner, actors, evaluators) and in evaluate and report: where your own "
                             "register_reward / register_observation / register_controller calls live. Each a module "
                             "name importable there (on PYTHONPATH: \"my_rewards\") or a .py file (relative to the "
                             "config file: \"my_rewards.py\"); docs/python_api.md, 'Your own reward, observation or controller'", [])
    tensorboard: str = doc("also write the run's curves as TensorBoard scalars to RUN_DIR/tensorboard: 'auto' (when "
                           "the tensorboard package is installed), true, or false (`dist-tlc tensorboard RUN_DIR` "
                           "writes them afterwards from the CSVs)", "auto")

    def validate(self) -> None:
        from .algos import ALGOS
        _choice("train.algo", self.algo, tuple(ALGOS))
        _range("train.workers", self.workers, 1, 1024)
        _range("train.max_steps", self.max_steps, 0, 10**12)
        _range("train.max_minutes", self.max_minutes, 0.0, 10**7)
        _range("train.eval_every_episodes", self.eval_every_episodes, 0, 10**6)
        _positive("train.eval_episodes", self.eval_episodes)
        _range("train.eval_every_epochs", self.eval_every_epochs, 1, 10**6)
        _range("train.evaluators", self.evaluators, 1, 64)
        _range("train.final_eval_wait_seconds", self.final_eval_wait_seconds, 0.0, 86400.0)
        _choice("train.best_metric", self.best_metric, ("mean_delay", "mean_waiting_time", "mean_queue", "mean_reward"))
        _positive("train.publish_every", self.publish_every)
        _positive("train.checkpoint_every", self.checkpoint_every)
        _positive("train.log_every_seconds", self.log_every_seconds)
        _choice("train.device", self.device, ("auto", "cpu", "cuda"))
        _choice("train.tensorboard", self.tensorboard, ("auto", "true", "false"))
        if self.tensorboard == "true":
            import importlib.util
            if importlib.util.find_spec("tensorboard") is None:
                raise ConfigError("train.tensorboard = true needs the tensorboard package (pip install tensorboard); "
                                  "the run's CSVs are written either way")


    @property
    def writes_tensorboard(self) -> bool:
        if self.tensorboard == "auto":
            import importlib.util
            return importlib.util.find_spec("tensorboard") is not None
        return self.tensorboard == "true"


@dataclass
class TransportConfig:
    host: str = doc("address the learner binds; anything but loopback needs CURVE keys or insecure = true", "127.0.0.1")
    data_port: int = doc("learner port for actor -> learner messages (0: pick a free one)", 0)
    param_port: int = doc("learner port for parameter broadcasts (0: pick a free one)", 0)
    keys_dir: str = doc("folder with CURVE keys made by `dist-tlc keys DIR` ('' : no encryption)", "")
    insecure: bool = doc("allow binding a non-loopback address without CURVE keys (logs a warning)", False)
    heartbeat_seconds: float = doc("actors send a heartbeat this often", 2.0)
    actor_timeout_seconds: float = doc("an actor silent this long is restarted by the launcher", 60.0)
    max_restarts: int = doc("an actor restarted this many times within restart_window_seconds is left down", 5)
    restart_window_seconds: float = doc("the window over which max_restarts counts", 600.0)
    pause_after_seconds: float = doc("an actor that has heard no parameters this long stops acting and waits for the learner to come back (it re-publishes every second)", 10.0)
    learner_timeout_seconds: float = doc("an actor that has heard no parameters this long assumes the learner is gone and exits", 120.0)
    startup_timeout_seconds: float = doc("the run fails (exit status 1) if no actor has made a decision this long after the start", 300.0)
    param_dtype: str = doc("dtype of the parameter broadcasts to actors: 'float32', or 'float16' (half the bytes on the wire; the learner keeps float32 master weights and applies every update to them; actors act with the rounded weights; evaluation requests and checkpoints stay float32)", "float32")
    forwarder: bool = doc("actors started with --connect share one parameter subscription per host (an XSUB/XPUB forwarder): the learner sends each broadcast once per host instead of once per actor", True)

    def validate(self) -> None:
        _choice("transport.param_dtype", self.param_dtype, ("float32", "float16"))
        _range("transport.data_port", self.data_port, 0, 65535)
        _range("transport.param_port", self.param_port, 0, 65535)
        _positive("transport.heartbeat_seconds", self.heartbeat_seconds)
        _positive("transport.actor_timeout_seconds", self.actor_timeout_seconds)
        _positive("transport.learner_timeout_seconds", self.learner_timeout_seconds)
        _positive("transport.pause_after_seconds", self.pause_after_seconds)
        _positive("transport.startup_timeout_seconds", self.startup_timeout_seconds)
        if self.pause_after_seconds > self.learner_timeout_seconds:
            raise ConfigError(f"transport.pause_after_seconds = {self.pause_after_seconds} must not exceed "
                              f"transport.learner_timeout_seconds = {self.learner_timeout_seconds}")
        _range("transport.max_restarts", self.max_restarts, 0, 10**6)
        _positive("transport.restart_window_seconds", self.restart_window_seconds)


# what actors, evaluator and learner of one run must agree on
IDENTITY = ("scenario", "env", "model", "a3c", "apex", "train.algo")
# keys of those sections that only the learner reads, left out of the fingerprint
LEARNER_ONLY = ("apex.prefetch", "apex.prefault")
# what may differ between a run and its --resume: budgets, actor count, intervals, device, transport
RESUMABLE = ("train.max_steps", "train.max_minutes", "train.workers", "train.log_every_seconds", "train.tensorboard",
             "train.best_metric", "train.evaluators",
             "train.checkpoint_every", "train.publish_every", "train.device", "apex.prefetch", "apex.prefault",
             "transport.*")


@dataclass
class Config:
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    a3c: A3CConfig = field(default_factory=A3CConfig)
    apex: ApexConfig = field(default_factory=ApexConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    warm_start: WarmStartConfig = field(default_factory=WarmStartConfig)
    transport: TransportConfig = field(default_factory=TransportConfig)
    source: str = field(default="", metadata={"doc": "file the config was read from (not a TOML key)"})

    def validate(self) -> "Config":
        # first: a plug-in registers the names that env.reward / env.observation are checked against
        base = Path(self.source).parent if self.source and Path(self.source).is_file() else None
        import_plugins(self.train.plugins, base)
        for f in fields(self):
            section = getattr(self, f.name)
            if dataclasses.is_dataclass(section):
                section.validate()
        return self

    def value(self, dotted: str) -> Any:
        """The value of 'section.key', or of a whole 'section' as a dict."""
        section, _, key = dotted.partition(".")
        if section not in {f.name for f in _sections()}:
            raise ConfigError(f"unknown section {section!r} in {dotted!r}")
        obj = getattr(self, section)
        if not key:
            return dataclasses.asdict(obj)
        if key not in {f.name for f in fields(obj)}:
            raise ConfigError(f"unknown key {dotted!r}")
        return getattr(obj, key)

    def fingerprint(self, parts: Sequence[str] = IDENTITY, extra: dict[str, Any] | None = None) -> str:
        """16 hex digits identifying the named sections / 'section.key' values (and `extra`).

        The default, IDENTITY, is what every process of one run must agree on (a remote actor
        with another config is refused); the report keys its baseline cache on the parts a
        baseline episode depends on."""
        data = {p: self.value(p) for p in parts}
        for key in LEARNER_ONLY:
            section, _, name = key.partition(".")
            if isinstance(data.get(section), dict):
                data[section].pop(name, None)
        if extra:
            data["extra"] = extra
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]

    def to_toml(self) -> str:
        lines = [f"# resolved dist_tlc config (from {self.source or 'defaults'})"]
        for f in _sections():
            lines.append(f"\n[{f.name}]")
            section = getattr(self, f.name)
            for sf in fields(section):
                lines.append(f"{sf.name} = {_toml_value(getattr(section, sf.name))}  # {sf.metadata.get('doc', '')}")
        return "\n".join(lines) + "\n"


def _sections() -> list[dataclasses.Field]:
    return [f for f in fields(Config) if f.name != "source"]


def from_dict(data: dict[str, Any], source: str = "", given_by: dict[str, str] | None = None) -> Config:
    """Build and validate a Config from parsed TOML; unknown keys and wrong types raise ConfigError.

    given_by: 'section.key' -> what set it other than the file ('--set', '--workers'): an error in such
    a key names that, not the file."""
    given_by = given_by or {}
    where = f" in {source}" if source else ""
    sections = {f.name: f for f in _sections()}
    cfg = Config(source=source)

    def blamed(e: ConfigError) -> ConfigError:
        by = given_by.get(e.key)
        if by is None:
            named = [k for k in given_by if k in str(e)]  # a rule between keys (env.yellow_time < env.delta_t)
            if not e.key and named:
                return ConfigError(f"{e} ({', '.join(f'{k} from {given_by[k]}' for k in named)}"
                                   f"{f'; the others{where}' if where else ''})")
            return ConfigError(f"{e}{where}", e.key, e.expected)
        value = _dotted(data, e.key)
        if by.startswith("--") and by != "--set" and e.expected:  # a flag of its own: --workers
            return ConfigError(f"{by} must be {e.expected}, got {value!r}", e.key, e.expected)
        return ConfigError(f"{by} {e.key}={value!r}: {e}", e.key, e.expected)

    for name, values in data.items():
        if name not in sections:
            by = next((b for k, b in given_by.items() if k.partition(".")[0] == name), None)
            raise ConfigError(f"unknown section [{name}]{f' (from {by})' if by else where}; expected one of "
                              f"{sorted(sections)}")
        if not isinstance(values, dict):
            raise ConfigError(f"[{name}]{where} must be a table of keys, got {type(values).__name__}")
        section = getattr(cfg, name)
        hints = get_type_hints(type(section))
        known = {f.name for f in fields(section)}
        for key, value in values.items():
            if key not in known:
                by = given_by.get(f"{name}.{key}")
                what = f"{by} {name}.{key}: unknown key" if by else f"unknown key {name}.{key}{where}"
                raise ConfigError(f"{what}; [{name}] has: {', '.join(sorted(known))}", f"{name}.{key}")
            try:
                setattr(section, key, _coerce(f"{name}.{key}", value, hints[key]))
            except ConfigError as e:
                raise blamed(e) from None
    try:
        return cfg.validate()
    except ConfigError as e:
        raise blamed(e) from None


def plugin_file(entry: str, base: Path | None = None) -> Path | None:
    """The file a train.plugins entry names (relative to `base`, else the working directory), or None
    for a module name."""
    if not (entry.endswith(".py") or "/" in entry or "\\" in entry):
        return None
    path = Path(entry).expanduser()
    return path if path.is_absolute() else (base or Path.cwd()) / path


def import_plugins(plugins: Sequence[str], base: Path | None = None) -> None:
    """Import each train.plugins entry once per process (a module name, or a .py file relative to
    `base`): its register_* calls run before anything looks a name up. A module that cannot be found
    or fails to import is a ConfigError naming it (and, for a failure, the file and line)."""
    import importlib
    import importlib.util
    import sys
    import traceback
    for entry in plugins:
        path = plugin_file(entry, base)
        try:
            if path is None:
                importlib.import_module(entry)
                continue
            path = path.resolve()
            if not path.is_file():
                raise ConfigError(f"train.plugins: {entry!r}: no such file {path}", "train.plugins")
            name = path.stem
            loaded = sys.modules.get(name)
            if loaded is not None:
                if Path(getattr(loaded, "__file__", "") or "").resolve() == path:
                    continue  # imported already in this process
                raise ConfigError(f"train.plugins: {entry!r}: a module named {name!r} is already imported from "
                                  f"{getattr(loaded, '__file__', None) or 'elsewhere'}; rename the file",
                                  "train.plugins")
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module  # as `import name` would: a second import finds it
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[name]
                raise
        except ConfigError:
            raise
        except ModuleNotFoundError as e:
            if path is None and e.name is not None and entry.startswith(e.name):
                raise ConfigError(f"train.plugins: no module {entry!r} here (sys.path: the working directory, "
                                  f"PYTHONPATH and the installed packages); put its folder on PYTHONPATH, or give "
                                  f"the file: \"path/to/{entry.replace('.', '/')}.py\" (relative to the config file)",
                                  "train.plugins") from None
            raise _plugin_failed(entry, e, traceback) from e
        except Exception as e:
            raise _plugin_failed(entry, e, traceback) from e


def _plugin_failed(entry: str, e: Exception, traceback: Any) -> ConfigError:
    frames = traceback.extract_tb(e.__traceback__)
    at = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
    return ConfigError(f"train.plugins: importing {entry!r} failed{at}: {type(e).__name__}: {e}", "train.plugins")


def _dotted(data: dict[str, Any], key: str) -> Any:
    section, _, name = key.partition(".")
    return data.get(section, {}).get(name) if isinstance(data.get(section), dict) else None


def shipped_configs_dir() -> Path:
    """The configs that ship with dist_tlc: configs/ in a checkout, dist_tlc/shipped_configs in a wheel."""
    checkout = Path(__file__).resolve().parent.parent / "configs"
    if checkout.is_dir():
        return checkout
    from importlib.resources import files
    return Path(str(files("dist_tlc.shipped_configs")))


def shipped_configs() -> list[str]:
    return sorted(p.stem for p in shipped_configs_dir().glob("*.toml"))


def config_path(name_or_path: str | Path) -> Path:
    """A config file by path, or a shipped one by name ('a3c_tuned', 'grid4x4_baselines.toml')."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.parent == Path(".") and (shipped_configs_dir() / p.with_suffix(".toml").name).is_file():
        return shipped_configs_dir() / p.with_suffix(".toml").name
    raise ConfigError(f"config file not found: {p} (nor a shipped config of that name; they are: "
                      f"{', '.join(shipped_configs())})")


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None,
                overrides_from: str | dict[str, str] = "override") -> Config:
    """Read a TOML config (a path, or the name of a shipped one; the defaults when None) and apply
    'section.key' overrides. overrides_from names where the overrides came from ('--set', or per key:
    {'train.workers': '--workers'}), so that an error in one names it rather than the file."""
    data: dict[str, Any] = {}
    source = ""
    if path is not None:
        p = path = config_path(path)
        try:
            data = tomllib.loads(p.read_text())
        except tomllib.TOMLDecodeError as e:
            raise ConfigError(f"{p} is not valid TOML: {e}") from None
        source = str(p)
    given_by: dict[str, str] = {}
    for dotted, value in (overrides or {}).items():
        section, _, key = dotted.partition(".")
        by = overrides_from if isinstance(overrides_from, str) else overrides_from.get(dotted, "override")
        if not key:
            raise ConfigError(f"{by} {dotted!r} must look like section.key")
        data.setdefault(section, {})[key] = value
        given_by[dotted] = by
    cfg = from_dict(data, source, given_by)
    if path is not None:
        _resolve_paths(cfg, Path(path).parent)
    return cfg


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """Command-line `--set section.key=value` items -> {section.key: value}. The value is read as
    TOML (3e-4, true, "camera", [1, 2]); anything else is taken as a plain string."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {item!r} must look like section.key=value")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare word is a string
        out[key.strip()] = value
    return out


def changed_keys(a: Config, b: Config) -> list[str]:
    """'section.key' names whose values differ between two configs."""
    return [f"{s.name}.{f.name}" for s in _sections() for f in fields(getattr(a, s.name))
            if getattr(getattr(a, s.name), f.name) != getattr(getattr(b, s.name), f.name)]


def resumable(key: str) -> bool:
    return any(key == r or (r.endswith(".*") and key.startswith(r[:-1])) for r in RESUMABLE)


def merge_for_resume(saved: Config, given: Config) -> Config:
    """The config a resumed run continues with: the saved one, with the keys of RESUMABLE taken
    from `given` (the command line). Any other key that differs is refused with one error, since
    it would silently not apply (a new seed, scenario or learning rate is a new run)."""
    changed = changed_keys(saved, given)
    refused = [k for k in changed if not resumable(k)]
    if refused:
        shown = ", ".join(f"{k} ({saved.value(k)!r} -> {given.value(k)!r})" for k in refused[:5])
        raise ConfigError(f"--resume cannot change {shown}{' ...' if len(refused) > 5 else ''}; only "
                          f"{', '.join(RESUMABLE)} may change on resume (start a new run for the rest)")
    out = dataclasses.replace(saved, **{s.name: dataclasses.replace(getattr(saved, s.name)) for s in _sections()})
    for key in changed:
        section, _, name = key.partition(".")
        setattr(getattr(out, section), name, getattr(getattr(given, section), name))
    return out


def _resolve_paths(cfg: Config, base: Path) -> None:
    """Scenario file paths in a config are relative to the config file, as a user would expect."""
    sc = cfg.scenario
    for attr in ("net_file", "sumocfg"):
        value = getattr(sc, attr)
        if value and not Path(value).is_absolute():
            setattr(sc, attr, str((base / value).resolve()))
    if sc.route_file:
        parts = [p.strip() for p in sc.route_file.split(",") if p.strip()]
        sc.route_file = ",".join(p if Path(p).is_absolute() else str((base / p).resolve()) for p in parts)
    if sc.sumo_args:  # file options of scenario.sumo_args, as SUMO reads them
        from .scenario.loader import resolve_sumo_args
        sc.sumo_args = resolve_sumo_args(sc.sumo_args, base)
    # a plug-in file too: the run's saved config.toml (what actors and evaluators read) names it absolutely
    cfg.train.plugins = [str(path.resolve()) if (path := plugin_file(p, base)) is not None else p
                         for p in cfg.train.plugins]


def _coerce(name: str, value: Any, expected: type) -> Any:
    if get_origin(expected) is list:  # list[str]: a TOML array of strings, or one string split at spaces
        if isinstance(value, str):
            import shlex
            return shlex.split(value)
        if isinstance(value, list) and all(isinstance(v, str) for v in value):
            return list(value)
        raise ConfigError(f"{name} must be a list of strings, got {type(value).__name__} {value!r}", name,
                          "a list of strings")
    if expected is bool:
        if isinstance(value, bool):
            return value
    elif expected is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif expected is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif expected is str:
        if isinstance(value, str):
            return value
        if isinstance(value, bool):  # a switch with a third value ('auto'): TOML true/false read as text
            return "true" if value else "false"
    raise ConfigError(f"{name} must be {expected.__name__}, got {type(value).__name__} {value!r}", name,
                      f"{'an' if expected is int else 'a'} {expected.__name__}")


def _toml_value(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _choice(name: str, value: Any, options: tuple) -> None:
    if value not in options:
        raise ConfigError(f"{name} = {value!r}; expected one of {list(options)}", name, f"one of {list(options)}")


def _range(name: str, value: float, lo: float, hi: float) -> None:
    if not lo <= value <= hi:
        raise ConfigError(f"{name} = {value!r}; expected a value in [{lo}, {hi}]", name, f"in [{lo}, {hi}]")


def _positive(name: str, value: float) -> None:
    if not value > 0:
        raise ConfigError(f"{name} = {value!r}; expected a value > 0", name, "> 0")


def describe() -> str:
    """Every section and key with its default and one-line doc (for --help-config)."""
    lines = []
    for f in _sections():
        lines.append(f"[{f.name}]")
        section = f.default_factory()  # type: ignore[misc]
        for sf in fields(section):
            lines.append(f"  {sf.name} = {_toml_value(getattr(section, sf.name))}\n      {sf.metadata.get('doc', '')}")
    return "\n".join(lines)
