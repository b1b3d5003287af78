"""The agent's network as the config describes it, and learned policies as controllers.

Shared by actors (through their algorithm's core), the evaluator and checkpoint controllers
(greedy), and the learner, which builds the same network without a simulator: the observation's
shape comes from the network file via `signal_layout`.
"""
from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from .algos import get_algo
from .config import Config, ConfigError, from_dict
from .models import IndependentNetworks, SignalEmbedding, build_torso, greedy_action, input_shape, takes_agent
from .observations import Observation, make_observation
from .scenario import ScenarioError, load_scenario, network_layout


def network_spec(cfg: Config) -> tuple[Observation, np.ndarray]:
    """(the observation every signal gets, the action mask (K x A) of the K controlled signals) of
    the configured scenario, without SUMO: in a network, observations have the network's most
    incoming lanes and greens (padded), actions its most greens."""
    return _spec(cfg)[:2]


def _spec(cfg: Config) -> tuple[Observation, np.ndarray, int]:
    """network_spec and the most incoming lanes a controlled signal has."""
    layout = list(network_layout(load_scenario(cfg.scenario), cfg.env.greens).values())
    n_actions = max(len(greens) for greens, _ in layout)
    mask = np.zeros((len(layout), n_actions), bool)
    for k, (greens, _) in enumerate(layout):
        mask[k, : len(greens)] = True
    lanes = max(len(incoming) for _, incoming in layout)
    return make_observation(cfg.env, lanes, n_actions), mask, lanes


def describe_spec(cfg: Config) -> str:
    """What a policy for this config's scenario looks like, in words: signals, lanes, actions, observation."""
    observation, mask, lanes = _spec(cfg)
    return (f"{len(mask)} signal{'s' if len(mask) != 1 else ''}, up to {lanes} incoming lanes and "
            f"{mask.shape[1]} actions a signal, {cfg.env.observation} observations of shape {tuple(observation.shape)}")


def observation_spec(cfg: Config) -> Observation:
    return network_spec(cfg)[0]


def policy_spec(cfg: Config) -> tuple[tuple[int, ...], int]:
    """(observation shape, number of actions) of the configured scenario, without SUMO."""
    obs = observation_spec(cfg)
    return obs.shape, obs.n_actions


def build_policy(cfg: Config, obs_shape: tuple[int, ...] | None = None, n_actions: int | None = None,
                 n_signals: int | None = None) -> nn.Module:
    """The algorithm's network (its head) on the torso the observation's shape calls for. With
    several signals, model.signal_identity says how they share it: a learned vector per signal
    ('embedding'), nothing ('shared'), or one network each ('independent')."""
    if obs_shape is None or n_actions is None or n_signals is None:
        observation, mask = network_spec(cfg)
        obs_shape, n_actions, n_signals = observation.shape, observation.n_actions, len(mask)
    algo, m = get_algo(cfg.train.algo), cfg.model
    if n_signals > 1 and m.signal_identity == "independent":
        return IndependentNetworks([algo.network(build_torso(obs_shape, m.snn_hidden), n_actions, m)
                                    for _ in range(n_signals)])
    torso = build_torso(obs_shape, m.snn_hidden)
    if n_signals > 1 and m.signal_identity == "embedding":
        torso = SignalEmbedding(torso, n_signals)
    return algo.network(torso, n_actions, m)


# ----------------------------------------------------------------- learned policies as controllers
OBS_FIELDS = ("observation", "frame_size", "frame_stack", "fov_m")  # how the policy sees
ACTION_FIELDS = ("greens",)  # which greens its actions are
TIMING_FIELDS = ("delta_t", "yellow_time", "min_green")  # what its actions mean
# the guard it was trained under travels with it: a checkpoint is a controller, safety limits included
SAFETY_FIELDS = ("max_green", "max_red", "max_red_by", "all_red", "clearance_hold")


class GreedyPolicy:
    """A controller (baselines.Controller) acting greedily with a live network: the in-training
    evaluator's, and a checkpoint's once loaded."""

    program = "agent"

    def __init__(self, model: nn.Module, name: str = "agent", source: str = "the policy"):
        self.model, self.name, self.source = model, name, source

    def reset(self, env: Any) -> None:
        want = input_shape(self.model)
        if tuple(env.observation_space.shape) != want:
            raise ValueError(f"{self.source}: the env's observations have shape {env.observation_space.shape}, "
                             f"the policy expects {want}")

    def act(self, obs: np.ndarray, info: dict) -> Any:
        """The best allowed green: for one observation an int, for a batch (K, ...) an array (K,)."""
        if tuple(obs.shape) == input_shape(self.model):
            return greedy_action(self.model, obs)
        agent = torch.arange(len(obs)) if takes_agent(self.model) else None  # rows are the signals, in order
        with torch.no_grad():
            out = self.model(torch.from_numpy(np.ascontiguousarray(obs)), agent)
        scores = (out[0] if isinstance(out, tuple) else out).numpy()
        mask = info.get("action_mask")
        if mask is not None:
            scores = np.where(mask, scores, -np.inf)
        return scores.argmax(axis=1)


class CheckpointController(GreedyPolicy):
    """The greedy policy of a checkpoint (a .pt file, or a run directory: its newest checkpoint;
    RUN_DIR/checkpoints/best.pt is the evaluated parameters that scored best, `train.best_metric`).

    The env is built with the checkpoint's observation settings and safety limits (`env_config`),
    so a camera agent and the baselines can share one evaluation command, each under its own
    rules; the decision timing must already agree.
    """

    def __init__(self, path: str, cfg: Config):
        from .rundir import RunDir

        p = Path(path)
        if p.is_dir():
            loaded = RunDir(p).load_latest_checkpoint()
            if loaded is None:
                raise FileNotFoundError(f"checkpoint:{path}: no readable checkpoint in {p / 'checkpoints'}")
            state, p = loaded
        elif p.is_file():
            state = read_checkpoint(p, f"checkpoint:{path}")
        else:
            raise FileNotFoundError(f"checkpoint:{path}: no such file or run directory")
        trained = trained_config(state, p, f"checkpoint:{path}")
        for f in TIMING_FIELDS:
            if getattr(trained.env, f) != getattr(cfg.env, f):
                raise ConfigError(f"checkpoint:{path} was trained with env.{f} = {getattr(trained.env, f)}, "
                                  f"the evaluation config has {getattr(cfg.env, f)}; make them equal")
        # a safety limit the evaluation config sets explicitly (not its default) wins: a guard can be
        # tried on a policy trained without it; the others are the checkpoint's own
        default_env = type(cfg.env)()
        safety = {f: getattr(trained.env, f) if getattr(cfg.env, f) == getattr(default_env, f) else getattr(cfg.env, f)
                  for f in SAFETY_FIELDS}
        self.env_config = replace(cfg.env, **{f: getattr(trained.env, f) for f in OBS_FIELDS + ACTION_FIELDS},
                                  **safety)
        self.trained_cfg = trained
        here = replace(cfg, env=self.env_config, train=trained.train, model=trained.model)
        model = build_policy(here)
        check_fits(model, state["model"], f"checkpoint:{path}", trained, here)
        model.load_state_dict(state["model"])
        model.eval()
        at = (f"best{state['best']['epoch']}" if "best" in state  # checkpoints/best.pt: the epoch that scored best
              else state["counters"]["updates"])
        super().__init__(model, f"{trained.train.algo}-{trained.env.observation}@{at}",
                         source=str(p))
        self.path = p
        # best.pt: chosen by its score on these seeds (the run's evaluator's), evaluate warns on reuse
        self.selected_on = (range(trained.train.eval_seed, trained.train.eval_seed + trained.train.eval_episodes)
                            if "best" in state else None)


def read_checkpoint(path: Path, what: str) -> dict[str, Any]:
    """A checkpoint file's contents; an empty, truncated or foreign file is one ConfigError naming it."""
    from .rundir import load_checkpoint
    try:
        return load_checkpoint(path)
    except Exception as e:  # noqa: BLE001 - torch.load raises EOFError, RuntimeError, UnpicklingError, ...
        why = str(e).strip().splitlines()[0] if str(e).strip() else "empty or truncated"
        raise ConfigError(f"{what}: {path} is not a readable dist_tlc checkpoint ({type(e).__name__}: "
                          f"{why})") from None


def trained_config(state: dict[str, Any], path: Path, what: str) -> Config:
    """The config a checkpoint was trained with (its saved config.toml text)."""
    try:
        return from_dict(tomllib.loads(state["config"]), source=str(path))
    except (KeyError, TypeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"{what}: {path} holds no readable training config ({type(e).__name__}: {e})") from None


def check_fits(model: nn.Module, weights: dict[str, Any], what: str, trained: Config, here: Config) -> None:
    """The checkpoint's weights against the network this scenario needs: a mismatch (another network's
    signals, lanes or greens, another observation) is one ConfigError naming both, before any episode."""
    mine = model.state_dict()
    shapes = [k for k in sorted(set(mine) & set(weights)) if tuple(mine[k].shape) != tuple(weights[k].shape)]
    differ = shapes + sorted(set(mine) ^ set(weights))  # a weight of another shape says most: first
    if not differ:
        return
    k = differ[0]
    shape = lambda d: tuple(d[k].shape) if k in d else "absent"  # noqa: E731
    try:
        theirs = describe_spec(trained)
    except (ScenarioError, ConfigError, OSError) as e:  # its files are not on this machine
        theirs = f"the scenario of {trained.source} (not readable here: {e})"
    raise ConfigError(f"{what} does not fit this scenario: it was trained for {theirs}; this scenario has "
                      f"{describe_spec(here)} ({len(differ)} weight{'s' if len(differ) != 1 else ''} differ, first "
                      f"{k}: {shape(weights)} in the checkpoint, {shape(mine)} here)")
