"""Actors: own one environment, act with the newest parameters, send gradients or transitions.

`Actor` is the process shell (parameters, heartbeats, episode reports, stop); the algorithm
lives in a small core with one method, `collect(runner) -> (arrays, meta, steps)`:
- `A3CActorCore`: rolls out up to M decisions, computes the actor-critic gradient locally.
- `ApexActorCore`: acts epsilon-greedy, builds n-step transitions with initial priorities, and
  sends each camera frame once (transitions reference frames by serial number).
The same classes run in the single-process debug mode and in actor processes.
"""
from __future__ import annotations

import logging
import time
from collections import OrderedDict, deque
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from .algos.a3c import a3c_loss, clip_grad_norm, n_step_returns
from .algos.dqn import NStepAccumulator, apex_epsilons, initial_priorities
from .config import Config
from .models import grads_to_arrays, load_arrays
from .policy import action_scores, as_batch
from .transport import Message

LOG = logging.getLogger("dist_tlc.actor")


def train_seed(master_seed: int, actor_id: int, episode: int, eval_seed: int) -> int:
    """Scenario seed of an actor's k-th training episode: a fixed stream per (seed, actor id), so a
    restarted actor continues its own stream; always below eval_seed (evaluation seeds are held out)."""
    return int(np.random.default_rng([master_seed, actor_id, episode]).integers(0, eval_seed))


class EpisodeRunner:
    """Steps an env across episodes. Resets lazily, so between episodes the env is free for an
    evaluator sharing the process (the debug mode) without disturbing the training stream."""

    def __init__(self, env: Any, seed_of_episode: Callable[[int], int], first_episode: int = 0):
        self.env, self.seed_of_episode = env, seed_of_episode
        self.episode = first_episode
        self.obs: np.ndarray | None = None
        self.finished: list[dict] = []  # metrics of episodes ended since the shell last took them

    @property
    def at_boundary(self) -> bool:
        return self.obs is None

    def ensure_started(self) -> np.ndarray:
        if self.obs is None:
            self.obs, _ = self.env.reset(seed=self.seed_of_episode(self.episode))
        return self.obs

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.ensure_started()
        obs, r, term, trunc, info = self.env.step(action)
        if term or trunc:
            self.finished.append({**info["episode"], "episode_index": self.episode,
                                  "sim_error": info.get("sim_error", "")})
            self.episode += 1
            self.obs = None
        else:
            self.obs = obs
        return obs, r, term, trunc, info


class A3CActorCore:
    """Paper Algorithm 2 on one actor: up to M steps with the current policy, then one gradient."""

    def __init__(self, cfg: Config, model: nn.Module, seed: int):
        self.cfg = cfg.a3c
        self.model = model
        self.gen = torch.Generator().manual_seed(seed)
        self.last_rollout: dict[str, Any] | None = None  # kept for tests and debugging

    def rejoin(self, runner: EpisodeRunner) -> None:
        """A new learner incarnation: nothing to discard, since every rollout starts after a
        parameter sync and the learner drops gradients stamped with another incarnation."""

    def collect(self, runner: EpisodeRunner) -> tuple[dict[str, np.ndarray], dict[str, Any], int]:
        obs_l, actions, rewards = [], [], []
        terminated = ended = False
        last_obs = None
        for _ in range(self.cfg.rollout_steps):
            obs = runner.ensure_started()
            with torch.no_grad():
                logits, _ = self.model(as_batch(obs))
            a = int(torch.multinomial(torch.softmax(logits[0], 0), 1, generator=self.gen).item())
            next_obs, r, terminated, truncated, _ = runner.step(a)
            obs_l.append(obs)
            actions.append(a)
            rewards.append(r)
            last_obs = next_obs
            if terminated or truncated:
                ended = True
                break
        batch = torch.from_numpy(np.stack(obs_l))
        logits, values = self.model(batch)
        with torch.no_grad():  # a time limit is not a terminal state: bootstrap from V(s_T)
            bootstrap = torch.zeros(()) if terminated else self.model(as_batch(last_obs))[1][0]
        dones = torch.zeros(len(rewards))
        dones[-1] = float(terminated)
        returns = n_step_returns(torch.tensor(rewards, dtype=torch.float32), dones, bootstrap, self.cfg.gamma)
        act_t = torch.tensor(actions)
        loss, stats = a3c_loss(logits, values, act_t, returns, self.cfg.value_coef, self.cfg.entropy_coef)
        self.model.zero_grad(set_to_none=True)
        loss.backward()
        stats["grad_norm"] = float(clip_grad_norm(self.model.parameters(), self.cfg.max_grad_norm))
        stats["loss"] = float(loss.detach())
        self.last_rollout = {"obs": batch, "actions": act_t, "rewards": list(rewards), "bootstrap": float(bootstrap),
                             "last_obs": last_obs, "terminated": terminated, "ended": ended}
        return grads_to_arrays(self.model), stats, len(actions)


class ApexActorCore:
    """Ape-X actor: fixed epsilon from the ladder, n-step transitions, priorities from its own Q."""

    def __init__(self, cfg: Config, model: nn.Module, actor_id: int, n_actors: int, seed: int):
        a = cfg.apex
        self.cfg, self.model = a, model
        self.epsilon = apex_epsilons(n_actors, a.eps_base, a.eps_alpha)[min(actor_id, n_actors - 1)]
        self.rng = np.random.default_rng(seed)
        self.stack = cfg.env.frame_stack if cfg.env.observation == "camera" else 1
        self.nstep = NStepAccumulator(a.n_step, a.gamma)
        # frame serials start at the wall clock in microseconds, so a restarted actor never reuses one
        self.next_serial = int(time.time() * 1e6)
        self.refs: deque[int] = deque(maxlen=self.stack)
        self.new_frames: list[tuple[int, np.ndarray]] = []
        self.q_of: OrderedDict[int, np.ndarray] = OrderedDict()  # newest frame serial -> Q(stack)

    def _add_frame(self, obs: np.ndarray, fresh_episode: bool) -> None:
        frame = obs[-1] if self.stack > 1 else obs
        serial = self.next_serial
        self.next_serial += 1
        self.new_frames.append((serial, np.array(frame)))
        if fresh_episode:  # the env repeats the first frame to fill the stack; so do the refs
            self.refs.extend([serial] * self.stack)
        else:
            self.refs.append(serial)
        self.q_of[serial] = action_scores(self.model, obs).numpy()
        while len(self.q_of) > 4 * (self.cfg.n_step + self.stack + self.cfg.send_every):
            self.q_of.popitem(last=False)

    def rejoin(self, runner: EpisodeRunner) -> None:
        """A new learner incarnation: it may never have seen our frames (a resume without the saved
        replay, or frames sent after its checkpoint). Drop the n-step window, whose transitions
        reference them, and send the current observation's frames again under new serials."""
        self.nstep = NStepAccumulator(self.cfg.n_step, self.cfg.gamma)
        self.new_frames, self.q_of = [], OrderedDict()
        self.refs.clear()
        if runner.obs is None:
            return  # between episodes: the next reset starts a fresh stack anyway
        obs = runner.obs
        for frame in (obs if self.stack > 1 else [obs]):
            self.new_frames.append((self.next_serial, np.array(frame)))
            self.refs.append(self.next_serial)
            self.next_serial += 1
        self.q_of[self.refs[-1]] = action_scores(self.model, obs).numpy()

    def collect(self, runner: EpisodeRunner) -> tuple[dict[str, np.ndarray], dict[str, Any], int]:
        out = []
        steps = 0
        for _ in range(self.cfg.send_every):
            if runner.at_boundary:
                self._add_frame(runner.ensure_started(), fresh_episode=True)
            refs = tuple(self.refs)
            q = self.q_of[refs[-1]]
            a = int(self.rng.integers(len(q))) if self.rng.random() < self.epsilon else int(np.argmax(q))
            next_obs, r, term, trunc, _ = runner.step(a)
            steps += 1
            self._add_frame(next_obs, fresh_episode=False)
            out += self.nstep.push(refs, a, r, done=term, truncated=trunc, next_obs_ref=tuple(self.refs))
            if term or trunc:
                break  # batches end at episode ends, so an evaluator may borrow the env in between
        return self._pack(out), {"epsilon": self.epsilon}, steps

    def _pack(self, trans: list) -> dict[str, np.ndarray]:
        frames = self.new_frames
        self.new_frames = []
        t = len(trans)
        obs_refs = np.array([tr.obs_ref for tr in trans], np.int64).reshape(t, self.stack)
        next_refs = np.array([tr.next_obs_ref for tr in trans], np.int64).reshape(t, self.stack)
        actions = np.array([tr.action for tr in trans], np.int64)
        returns = np.array([tr.n_step_return for tr in trans], np.float32)
        discounts = np.array([tr.discount for tr in trans], np.float32)
        dones = np.array([tr.done for tr in trans], np.bool_)
        n_act = len(next(iter(self.q_of.values())))
        q_s = np.array([self.q_of[r[-1]] for r in obs_refs]).reshape(t, n_act)
        q_n = np.array([self.q_of[r[-1]] for r in next_refs]).reshape(t, n_act)
        prios = initial_priorities(q_s, actions, returns, discounts, dones, q_n) if t else np.zeros(0, np.float32)
        fshape = frames[0][1].shape if frames else ()
        return {"frame_serials": np.array([s for s, _ in frames], np.int64),
                "frames": np.stack([f for _, f in frames]) if frames else np.zeros((0, *fshape), np.uint8),
                "obs_refs": obs_refs, "next_obs_refs": next_refs, "actions": actions, "returns": returns,
                "discounts": discounts, "dones": dones, "priorities": prios}


class Actor:
    """Process shell around a core: newest parameters in, gradients/transitions and reports out."""

    def __init__(self, cfg: Config, actor_id: int, core: Any, runner: EpisodeRunner, transport: Any,
                 run_id: str | None, incarnation: int | None = None, config_hash: str = ""):
        self.cfg, self.actor_id, self.core, self.runner, self.transport = cfg, actor_id, core, runner, transport
        self.run_id = run_id  # None: a remote actor adopts the run id of the first parameters it sees
        self.config_hash = config_hash
        self.param_version = -1
        self.seq = 0
        self.incarnation = incarnation if incarnation is not None else int(time.time() * 1000) % (1 << 40)
        self.stopped = False
        self.steps = 0
        self._last_heartbeat = 0.0
        self._last_params = time.monotonic()
        self.learner_token: str | None = None  # the learner incarnation whose parameters we act with
        self.paused = False  # no parameters for transport.pause_after_seconds: wait, don't act
        self.rejoins = 0  # times a restarted learner was joined
        self.kind = "gradients" if isinstance(core, A3CActorCore) else "transitions"

    def _message(self, kind: str, arrays: dict | None = None, meta: dict | None = None) -> Message:
        self.seq += 1
        meta = {**(meta or {}), "seq": self.seq, "incarnation": self.incarnation, "learner": self.learner_token}
        return Message(kind=kind, run_id=self.run_id, actor_id=self.actor_id,
                       param_version=self.param_version, meta=meta, arrays=arrays or {})

    def sync_params(self, timeout_ms: int = 0) -> bool:
        """Load the newest published parameters; True if they changed."""
        msg = self.transport.poll_params(timeout_ms)
        now = time.monotonic()
        t = self.cfg.transport
        if msg is None:
            silent = now - self._last_params
            if silent > t.learner_timeout_seconds:
                LOG.warning("actor %d: no parameters for %.0f s; the learner is gone, exiting", self.actor_id, silent)
                self.stopped = True  # the learner re-publishes every second: this long means it is gone
            elif silent > t.pause_after_seconds and not self.paused:
                # Acting on would only fill the send queue with work no learner will take (and a full
                # queue times out); wait for a learner to come back on the same address instead.
                LOG.warning("actor %d: no parameters for %.0f s; pausing until the learner is back (giving up "
                            "after %.0f s)", self.actor_id, silent, t.learner_timeout_seconds)
                self.paused = True
            return False
        self._last_params = now
        if self.paused:
            LOG.warning("actor %d: parameters again after a pause; acting on", self.actor_id)
            self.paused = False
        token = msg.meta.get("learner")
        if token != self.learner_token:
            if self.learner_token is not None:  # a restarted learner (--resume) on the same address
                self.rejoins += 1
                LOG.warning("actor %d: a new learner incarnation (%s, at update %d); discarding unsent work "
                            "and rejoining", self.actor_id, token, msg.param_version)
                self.core.rejoin(self.runner)
            self.learner_token = token
        theirs = msg.meta.get("config_hash", "")
        if self.config_hash and theirs and theirs != self.config_hash:
            raise RuntimeError(f"actor {self.actor_id}: the learner runs a different config (hash {theirs} != "
                               f"{self.config_hash}); start actors with the learner's config file")
        if self.run_id is None:
            self.run_id = self.transport.run_id = msg.run_id
        if msg.meta.get("stop"):
            self.stopped = True
        if msg.param_version != self.param_version and msg.arrays:
            load_arrays(self.core.model, msg.arrays)
            self.param_version = msg.param_version
            return True
        return False

    def heartbeat(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.run_id is None:  # not joined yet: nothing the learner would accept
            return
        if force or now - self._last_heartbeat >= self.cfg.transport.heartbeat_seconds:
            self._last_heartbeat = now
            self.transport.send(self._message("heartbeat", meta={"steps_total": self.steps,
                                                                  "episode": self.runner.episode}))

    def step(self) -> int:
        """One unit of work: a rollout (A3C) or a batch of transitions (Ape-X). Returns decisions made."""
        self.sync_params()
        if self.param_version < 0:  # never act before the learner's first parameters
            self.sync_params(timeout_ms=100)
            self.heartbeat()
            return 0
        if self.stopped:
            return 0
        if self.paused:  # the learner is away: wait for its parameters without acting or sending
            self.sync_params(timeout_ms=500)
            return 0
        arrays, meta, steps = self.core.collect(self.runner)
        self.steps += steps
        self.transport.send(self._message(self.kind, arrays, {**meta, "steps": steps}))
        for ep in self.runner.finished:
            self.transport.send(self._message("episode", meta=ep))
        self.runner.finished.clear()
        self.heartbeat()
        return steps

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        self.heartbeat(force=True)
        while not self.stopped and not should_stop():
            self.step()
