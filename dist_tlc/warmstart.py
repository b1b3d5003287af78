"""Warm start: the shared policy imitates the best baseline before it learns (docs/design.md,
"Warm start").

A traffic engineer's first question about a learned controller is whether it is at least as good
as what the junction runs today. `warm_start.teacher` makes the run begin there: the teacher (a
baseline controller, or `best` of max-pressure and actuated on one episode each) drives a few
episodes of the run's own env, every signal's observation and the teacher's green at each decision
are recorded, and the learner's network is trained on them before its first parameters go out:

- A3C: cross-entropy of the policy on the teacher's green (behaviour cloning) plus the critic
  regressed on the teacher's discounted return under the run's reward;
- Ape-X: DQfD's large-margin loss (Hester et al. 2018), max_a[Q(s,a) + l (a != a_E)] - Q(s,a_E),
  which makes the teacher's green the greedy one by a margin, plus Q(s, a_E) regressed on the
  teacher's discounted return; the target network is then synced.

The algorithm's optimizer starts fresh afterwards. The label of a decision is the green the teacher
had shown at the end of the step (for max-pressure the green it asked for, unless min green held
the current one; for actuated and network-program the green SUMO's program showed). Camera observations are stored as each decision's newest
frame and re-stacked when sampled, so an hour of a 16-signal grid is ~180 MB, not 4x that.
"""
from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .config import Config

CANDIDATES = ("max-pressure", "actuated")  # what teacher "best" chooses from
DEMO_ACTOR_ID = 10_000  # the demonstrations' seed stream: train_seed(seed, DEMO_ACTOR_ID + episode, ...)


@dataclass
class Episode:
    """One teacher episode: per decision t, every signal's newest frame, the teacher's green and the reward."""

    teacher: str
    seed: int
    frames: np.ndarray  # (T, K, *frame_shape)
    actions: np.ndarray  # (T, K) int
    rewards: np.ndarray  # (T, K) float
    metrics: dict[str, Any] = field(default_factory=dict)  # the episode's row (mean_delay, ...)


def demo_seeds(cfg: Config, n: int, first: int = 0) -> list[int]:
    from .actor import train_seed
    return [train_seed(cfg.train.seed, DEMO_ACTOR_ID + k, 0, cfg.train.eval_seed) for k in range(first, first + n)]


def record(cfg: Config, teacher: str, seed: int, progress: Callable[[str], None] | None = None,
           frames: bool = True) -> Episode:
    """One episode of `teacher` in the run's env (its observation, reward and timing; the teacher runs
    by a baseline's rules, without the agent's safety limits, as in `evaluate`). frames=False: the
    episode's decisions, rewards and row without its frames (an episode that only helps choose the
    teacher; a 15-signal hour's frames are ~180 MB)."""
    from .env import make_network_env
    from .episodes import baseline_env, make_controller

    controller = make_controller(teacher, cfg)
    env_cfg = baseline_env(cfg.env)
    with make_network_env(dataclasses.replace(cfg, env=env_cfg), program=controller.program) as env:
        obs_space = env.observations[0]
        newest = (lambda o: o[:, -1]) if obs_space.stacked else (lambda o: o)
        obs, info = env.reset(seed=seed)
        controller.reset(env)
        seen, actions, rewards = [], [], []
        t0 = time.monotonic()
        while "episode_metrics" not in info:
            act = controller.act(obs, info)
            if frames:
                seen.append(newest(obs).copy())
            obs, r, _, _, info = env.step(act)
            # the green the teacher had shown by the end of the step: what its decision did (a request
            # held back by min_green keeps the current green; SUMO's own programs are read this way)
            actions.append(np.asarray(info["green"], np.int64).reshape(env.n_agents))
            rewards.append(np.asarray(r, np.float64).reshape(env.n_agents))
        row = {k: v for k, v in info["episode_metrics"].items() if k != "signals"}
    if progress is not None:
        progress(f"warm start: {teacher} on seed {seed}: {len(actions)} decisions x {len(actions[0])} signals, "
                 f"network delay {row['mean_delay']:.2f} s/trip ({time.monotonic() - t0:.0f} s)")
    shown = np.stack(seen) if frames else np.zeros((0, env.n_agents), np.uint8)
    return Episode(teacher, seed, shown, np.stack(actions), np.stack(rewards), row)


def choose_and_record(cfg: Config, record_fn: Callable[[list[tuple[str, int, bool]]], list[Episode]],
                      progress: Callable[[str], None] | None = None) -> tuple[str, list[Episode]]:
    """The teacher and its demonstration episodes. `record_fn` runs a list of (teacher, seed, frames)
    jobs (in parallel processes, or one after another) and returns their episodes in order."""
    ws = cfg.warm_start
    seeds = demo_seeds(cfg, ws.episodes)
    if ws.teacher != "best":
        return ws.teacher, record_fn([(ws.teacher, s, True) for s in seeds])
    # Every candidate on every choice seed (the demonstration seeds, then more up to choose_episodes),
    # chosen by its mean network delay over them. Two seeds picked the worse one where the two are
    # close and the seeds vary more than they differ (a10kw: max-pressure 23.87 against actuated 24.56
    # s/trip on 2 seeds, 34.24 against 29.29 on 20 evaluation seeds; one seed alone ran 24.6-38.6).
    choice = demo_seeds(cfg, max(ws.episodes, ws.choose_episodes))
    jobs = [(c, s, s in seeds) for c in CANDIDATES for s in choice]
    trial = {(c, s): e for (c, s, _), e in zip(jobs, record_fn(jobs))}
    mean = {c: float(np.mean([trial[c, s].metrics["mean_delay"] for s in choice])) for c in CANDIDATES}
    best = min(CANDIDATES, key=lambda c: mean[c])
    if progress is not None:
        progress(f"warm start: teacher 'best' is {best} (mean network delay over {len(choice)} seed(s): "
                 + ", ".join(f"{c} {mean[c]:.2f}" for c in CANDIDATES) + " s/trip)")
    return best, [trial[best, s] for s in seeds]


def discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """(T, K) -> (T, K): G_t = r_t + gamma G_{t+1}, G after the last decision 0 (the episode's end)."""
    out = np.zeros_like(rewards, dtype=np.float64)
    g = np.zeros(rewards.shape[1])
    for t in range(rewards.shape[0] - 1, -1, -1):
        g = rewards[t] + gamma * g
        out[t] = g
    return out


class Demonstrations:
    """The episodes as samples (episode, decision, signal), split into training and held-out decisions
    (the last `holdout` share of each episode), with observations re-stacked on demand."""

    def __init__(self, episodes: list[Episode], stack: int, stacked: bool, gamma: float, holdout: float):
        self.episodes, self.stack, self.stacked = episodes, stack, stacked
        self.returns = [discounted(e.rewards, gamma).astype(np.float32) for e in episodes]
        train, held = [], []
        for i, e in enumerate(episodes):
            T, K = e.actions.shape
            cut = T - int(round(holdout * T))
            grid = np.stack(np.meshgrid(np.arange(T), np.arange(K), indexing="ij"), -1).reshape(-1, 2)
            rows = np.column_stack([np.full(len(grid), i), grid])
            train.append(rows[rows[:, 1] < cut])
            held.append(rows[rows[:, 1] >= cut])
        self.train = np.concatenate(train)
        self.held = np.concatenate(held)

    def batch(self, rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(observations, signal index, teacher's green, discounted return) of these (episode, t, k) rows."""
        obs, agents, acts, rets = [], [], [], []
        for i, t, k in rows:
            e = self.episodes[i]
            if self.stacked:  # the env's rule: newest last, the first frame repeated at a reset
                idx = np.maximum(np.arange(t - self.stack + 1, t + 1), 0)
                obs.append(e.frames[idx, k])
            else:
                obs.append(e.frames[t, k])
            agents.append(k)
            acts.append(e.actions[t, k])
            rets.append(self.returns[i][t, k])
        return (torch.from_numpy(np.stack(obs)), torch.tensor(agents), torch.tensor(acts),
                torch.tensor(rets, dtype=torch.float32))


def demonstrations(cfg: Config, algo: str, observation: Any, episodes: list[Episode]) -> Demonstrations:
    """The run's teacher episodes as samples, with the returns of the algorithm's discount."""
    gamma = cfg.a3c.gamma if algo == "a3c" else cfg.apex.gamma
    return Demonstrations(episodes, observation.stack, observation.stacked, gamma, cfg.warm_start.holdout)


def losses(model: nn.Module, algo: str, batch: tuple, mask: torch.Tensor, takes_agent: bool,
           margin: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(imitation, value) losses of a demonstration batch: A3C, the policy's cross-entropy on the
    teacher's green and the critic's squared error on its return; Ape-X, DQfD's large margin and
    Q(s, a_E)'s squared error on the return."""
    from .algos.core import LOGIT_MASK, masked
    obs, ks, acts, rets = batch
    scores, values = _scores(model, obs, ks, takes_agent)
    m = mask[ks]
    if algo == "a3c":
        return (F.cross_entropy(masked(scores, m, LOGIT_MASK), acts),
                0.5 * (values.reshape(-1) - rets).pow(2).mean())
    q_e = scores.gather(1, acts[:, None])[:, 0]
    bonus = margin * (torch.arange(scores.shape[1])[None, :] != acts[:, None]).float()
    return (masked(scores + bonus, m).max(1).values - q_e).mean(), 0.5 * (q_e - rets).pow(2).mean()


class KeepImitating:
    """warm_start.keep_weight: after the warm start, every keep_every learner updates one step of the
    imitation loss on the demonstrations (its own Adam), weighted keep_weight x (1 - updates /
    keep_updates): the policy stays near the teacher while RL moves it where its reward says.
    With keep_rearm > 0, an evaluation that comes back more than that fraction worse than epoch 0's
    (the clone's, `on_evaluation`) starts the decay again from keep_weight at the current update.
    Installed around the core's update entry (A3C: each applied gradient; Ape-X: each update).
    Its state goes into the core's checkpoints ("keep_imitating", state_dict): which teacher episodes
    it learns from and where its decay, optimizer and sampling stream stand, so that a resumed run
    (resume_anchor) re-records those episodes and goes on as the run would have."""

    def __init__(self, core: Any, algo: str, demos: Demonstrations, mask: np.ndarray, cfg: Config):
        from .models import takes_agent
        self.core, self.algo, self.demos, self.ws = core, algo, demos, cfg.warm_start
        self.mask = torch.from_numpy(np.asarray(mask, bool))
        self.agent = takes_agent(core.model)
        self.opt = torch.optim.Adam(core.model.parameters(), lr=cfg.warm_start.lr * 0.2)
        self.gen = np.random.default_rng([cfg.train.seed, DEMO_ACTOR_ID, 1])
        self.steps = 0
        self.last_loss = float("nan")
        self._seen = core.updates
        self.armed_at = 0  # the update the decay counts from: 0, or the last re-arm
        self.rearms = 0
        self.teacher = demos.episodes[0].teacher if demos.episodes else ""  # what resume_anchor records again
        self.seeds = tuple(int(e.seed) for e in demos.episodes)
        self.digest = actions_digest(demos.episodes)

    def state_dict(self) -> dict[str, Any]:
        """Plain values, tensors and JSON text (a weights_only checkpoint holds nothing else)."""
        return {"teacher": self.teacher, "seeds": list(self.seeds), "actions_digest": self.digest,
                "armed_at": self.armed_at, "rearms": self.rearms, "steps": self.steps, "seen": self._seen,
                "last_loss": self.last_loss, "optimizer": self.opt.state_dict(),
                "gen": json.dumps(self.gen.bit_generator.state)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.armed_at, self.rearms, self.steps = int(state["armed_at"]), int(state["rearms"]), int(state["steps"])
        self._seen, self.last_loss = int(state["seen"]), float(state["last_loss"])
        self.opt.load_state_dict(state["optimizer"])
        self.gen.bit_generator.state = json.loads(state["gen"])

    def weight(self) -> float:
        return self.ws.keep_weight * max(0.0, 1.0 - (self.core.updates - self.armed_at) / self.ws.keep_updates)

    def on_evaluation(self, worse_by: float) -> None:
        """An evaluation `worse_by` (a fraction) worse than epoch 0's (negative: better)."""
        if self.ws.keep_rearm > 0 and worse_by > self.ws.keep_rearm:
            self.armed_at = self.core.updates
            self.rearms += 1

    def after_update(self) -> None:
        if self.core.updates - self._seen < self.ws.keep_every:
            return
        self._seen = self.core.updates
        w = self.weight()
        if w <= 0:
            return
        batch = self.demos.batch(self.demos.train[self.gen.integers(0, len(self.demos.train), self.ws.batch_size)])
        imitation, _ = losses(self.core.model, self.algo, batch, self.mask, self.agent, self.ws.margin)
        self.opt.zero_grad(set_to_none=True)
        (w * imitation).backward()
        torch.nn.utils.clip_grad_norm_(self.core.model.parameters(), 40.0)
        self.opt.step()
        self.core.model.zero_grad(set_to_none=True)  # the algorithm's own step starts from clean grads
        self.steps += 1
        self.last_loss = float(imitation.detach())

    def install(self) -> None:
        """Wrap the core's entry points so that after_update runs after each of its updates."""
        core = self.core
        if self.algo == "a3c":
            inner = core.on_message

            def on_message(msg):
                why = inner(msg)
                if why is None:
                    self.after_update()
                return why
            core.on_message = on_message
        else:
            inner_update = core.update

            def update():
                did = inner_update()
                if did:
                    self.after_update()
                return did
            core.update = update
        inner_metrics = core.metrics

        def metrics():
            out = inner_metrics()
            out["warm_start/keep_weight"] = self.weight()
            out["warm_start/keep_steps"] = float(self.steps)
            out["warm_start/imitation_loss"] = self.last_loss  # nan before the first step
            if self.ws.keep_rearm > 0:
                out["warm_start/rearms"] = float(self.rearms)
            return out
        core.metrics = metrics
        core.on_evaluation = self.on_evaluation
        inner_state = core.state_dict

        def state_dict():
            return {**inner_state(), "keep_imitating": self.state_dict()}
        core.state_dict = state_dict


def actions_digest(episodes: list[Episode]) -> str:
    """The teacher's greens of `episodes`, hashed: a re-recording that differs is another demonstration."""
    import hashlib
    h = hashlib.sha256()
    for e in episodes:
        h.update(f"{e.teacher}/{e.seed}/{e.actions.shape}".encode())
        h.update(np.ascontiguousarray(e.actions, np.int64).tobytes())
    return h.hexdigest()[:16]


def anchor_can_act(cfg: Config, updates: int, saved: dict[str, Any]) -> bool:
    """Whether the anchor saved at `updates` would still step: a weight left, or keep_rearm to restart it."""
    ws = cfg.warm_start
    return ws.keep_weight > 0 and (ws.keep_rearm > 0 or updates - int(saved["armed_at"]) < ws.keep_updates)


def resume_anchor(cfg: Config, core: Any, algo: str, action_mask: np.ndarray, observation: Any,
                  record_fn: Callable[[list[tuple[str, int, bool]]], list[Episode]], saved: dict[str, Any],
                  progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """A resumed run's imitation anchor (warm_start.keep_weight), as its checkpoint left it: the
    teacher's demonstration episodes recorded again (same files, config and seeds: the same
    episodes, checked by their digest), the decay, its optimizer and sampling stream restored.
    Returns what the run's event records; the anchor is not installed when it could no longer step."""
    say = progress or (lambda line: None)
    if not anchor_can_act(cfg, core.updates, saved):
        say("resume: the imitation anchor had faded by the checkpoint (and keep_rearm is 0): none to restore")
        return {"restored": False, "why": "faded"}
    seeds = [int(x) for x in saved["seeds"]]
    say(f"resume: recording {saved['teacher']}'s {len(seeds)} demonstration episode(s) again for the imitation "
        "anchor (warm_start.keep_weight)")
    demos = demonstrations(cfg, algo, observation, record_fn([(saved["teacher"], seed, True) for seed in seeds]))
    keep = KeepImitating(core, algo, demos, action_mask, cfg)
    keep.load_state_dict(saved)
    same = keep.digest == saved["actions_digest"]
    if not same:
        say(f"resume: WARNING the re-recorded demonstrations differ from the run's (digest {keep.digest}, was "
            f"{saved['actions_digest']}): the simulation changed since (SUMO's version?); the anchor goes on "
            "with the new recording")
    keep.install()
    say(f"resume: imitation anchor restored (weight {keep.weight():.3f} at update {core.updates}, "
        f"{keep.rearms} re-arm(s) so far)")
    return {"restored": True, "weight": round(keep.weight(), 4), "rearms": keep.rearms, "same_demonstrations": same}


def _scores(model: nn.Module, obs: torch.Tensor, agents: torch.Tensor, takes_agent: bool):
    out = model(obs, agents if takes_agent else None)
    return out if isinstance(out, tuple) else (out, None)


def pretrain(model: nn.Module, algo: str, demos: Demonstrations, mask: np.ndarray, cfg: Config,
             progress: Callable[[str], None] | None = None) -> dict[str, float]:
    """Train `model` on the demonstrations in place; returns the figures the run records:
    agreement with the teacher on held-out and training decisions, the final losses, samples."""
    import os
    threads = torch.get_num_threads()
    torch.set_num_threads(max(threads, os.cpu_count() or 1))  # nothing else runs yet: every core
    try:
        return _pretrain(model, algo, demos, mask, cfg, progress)
    finally:
        torch.set_num_threads(threads)


def _pretrain(model: nn.Module, algo: str, demos: Demonstrations, mask: np.ndarray, cfg: Config,
              progress: Callable[[str], None] | None) -> dict[str, float]:
    from .models import takes_agent

    ws = cfg.warm_start
    gen = np.random.default_rng([cfg.train.seed, DEMO_ACTOR_ID])
    mask_t = torch.from_numpy(np.asarray(mask, bool))
    agent = takes_agent(model)
    opt = torch.optim.Adam(model.parameters(), lr=ws.lr)
    t0 = time.monotonic()
    last: dict[str, float] = {}
    model.train()
    for u in range(ws.updates):
        batch = demos.batch(demos.train[gen.integers(0, len(demos.train), ws.batch_size)])
        imitation, value = losses(model, algo, batch, mask_t, agent, ws.margin)
        loss = imitation + ws.value_weight * value
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 40.0)
        opt.step()
        last = {"imitation_loss": float(imitation.detach()), "value_loss": float(value.detach())}
        if progress is not None and (u + 1) % max(1, ws.updates // 5) == 0:
            progress(f"warm start: update {u + 1}/{ws.updates}: imitation loss {last['imitation_loss']:.3f}, "
                     f"value loss {last['value_loss']:.3f} ({time.monotonic() - t0:.0f} s)")
    model.eval()
    return {**last, "agreement_held_out": agreement(model, demos, demos.held, mask_t, agent),
            "agreement_train": agreement(model, demos, demos.train[:: max(1, len(demos.train) // 2000)], mask_t, agent),
            "samples": int(len(demos.train)), "held_out_samples": int(len(demos.held)),
            "seconds": round(time.monotonic() - t0, 1)}


@torch.no_grad()
def agreement(model: nn.Module, demos: Demonstrations, rows: np.ndarray, mask: torch.Tensor, takes_agent: bool) -> float:
    """Share of these decisions where the network's greedy green is the teacher's."""
    from .algos.core import masked
    if len(rows) == 0:
        return float("nan")
    hits = 0
    for start in range(0, len(rows), 256):
        obs, ks, acts, _ = demos.batch(rows[start:start + 256])
        scores, _ = _scores(model, obs, ks, takes_agent)
        hits += int((masked(scores, mask[ks]).argmax(1) == acts).sum())
    return hits / len(rows)


def record_in_this_process(cfg: Config, progress: Callable[[str], None] | None = None
                           ) -> Callable[[list[tuple[str, int, bool]]], list[Episode]]:
    return lambda jobs: [record(cfg, teacher, seed, progress, frames) for teacher, seed, frames in jobs]


def _record_job(cfg_text: str, teacher: str, seed: int, frames: bool) -> Episode:  # a pool process: one simulation each
    import tomllib

    from .config import from_dict
    torch.set_num_threads(1)
    return record(from_dict(tomllib.loads(cfg_text), source="(from the learner)"), teacher, seed, frames=frames)


def record_in_processes(cfg: Config, workers: int, progress: Callable[[str], None] | None = None
                        ) -> Callable[[list[tuple[str, int, bool]]], list[Episode]]:
    """Jobs in up to `workers` fresh processes at a time (libsumo: one simulation per process)."""
    import os

    from . import procs

    def run(jobs: list[tuple[str, int, bool]]) -> list[Episode]:
        text = cfg.to_toml()
        with procs.context().Pool(min(workers, len(jobs)), maxtasksperchild=1, initializer=procs.prepare_child,
                                  initargs=(dict(os.environ), os.getpid())) as pool:
            out = pool.starmap(_record_job, [(text, teacher, seed, frames) for teacher, seed, frames in jobs])
        if progress is not None:
            for e in out:
                progress(f"warm start: {e.teacher} on seed {e.seed}: {e.actions.shape[0]} decisions x "
                         f"{e.actions.shape[1]} signals, network delay {e.metrics['mean_delay']:.2f} s/trip")
        return out
    return run


def warm_start(cfg: Config, core: Any, algo: str, observation: Any, action_mask: np.ndarray,
               record_fn: Callable[[list[tuple[str, int, bool]]], list[Episode]],
               progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Choose the teacher, record its episodes, train the core's network on them, give the core a
    fresh optimizer (and Ape-X a synced target). Returns what the run's event records."""
    teacher, episodes = choose_and_record(cfg, record_fn, progress)
    demos = demonstrations(cfg, algo, observation, episodes)
    figures = pretrain(core.model, algo, demos, action_mask, cfg, progress)
    from .algos.core import make_adam
    lr = cfg.a3c.lr if algo == "a3c" else cfg.apex.lr
    core.optimizer = make_adam(core.model.parameters(), lr)
    if hasattr(core, "target"):
        core.target.load_state_dict(core.model.state_dict())
    if cfg.warm_start.keep_weight > 0:
        KeepImitating(core, algo, demos, action_mask, cfg).install()
    teacher_delay = float(np.mean([e.metrics["mean_delay"] for e in episodes]))
    out = {"teacher": teacher, "episodes": len(episodes), "seeds": [e.seed for e in episodes],
           "teacher_mean_delay": round(teacher_delay, 4), **figures}
    if progress is not None:
        progress(f"warm start done: the network picks {teacher}'s green on {100 * figures['agreement_held_out']:.1f}% "
                 f"of held-out decisions ({100 * figures['agreement_train']:.1f}% of training ones), "
                 f"{figures['samples']} samples, {figures['seconds']:.0f} s")
    return out


__all__ = ["Episode", "Demonstrations", "record", "choose_and_record", "pretrain", "agreement", "warm_start",
           "record_in_this_process", "record_in_processes", "demo_seeds", "discounted", "CANDIDATES", "KeepImitating",
           "resume_anchor", "anchor_can_act", "actions_digest", "demonstrations"]
