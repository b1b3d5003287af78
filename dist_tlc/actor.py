"""Actors: own one environment, act with the newest parameters, send what the algorithm makes.

`Actor` is the process shell (parameters, versions, learner incarnations, pauses, heartbeats,
episode reports, stop); the algorithm is an `ActorCore` (algos/core.py) with
`collect(runner) -> (arrays, meta, steps)` and `rejoin(runner)`, built from the `ALGOS` entry.
The same classes run in the single-process debug mode and in actor processes.
"""
from __future__ import annotations

import logging
import time
from typing import Any, Callable

import numpy as np

from .algos.core import ActorCore
from .config import Config
from .models import load_arrays
from .transport import Message, TransportTimeout
from .transport.messages import ActorTransport, new_incarnation

LOG = logging.getLogger("dist_tlc.actor")

# how often an actor process looks for the learner's stop (and its parent) between two decisions of
# a rollout: a look is a non-blocking poll of the parameter socket, a getppid and, when a broadcast
# is waiting, its header; the newest broadcast is held for the next rollout, never loaded mid-rollout
STOP_POLL_SECONDS = 0.5


class Interrupted(Exception):
    """Raised by EpisodeRunner.step, before a decision, when the actor process is to stop."""


def train_seed(master_seed: int, actor_id: int, episode: int, eval_seed: int) -> int:
    """Scenario seed of an actor's k-th training episode: a fixed stream per (seed, actor id), so a
    restarted actor continues its own stream; always below eval_seed (evaluation seeds are held out)."""
    return int(np.random.default_rng([master_seed, actor_id, episode]).integers(0, eval_seed))


class EpisodeRunner:
    """Steps a NetworkEnv across episodes, every signal at once (observations (K, ...), actions and
    rewards (K,)). Resets lazily, so between episodes the env is free for an evaluator sharing the
    process (the debug mode) without disturbing the training stream."""

    def __init__(self, env: Any, seed_of_episode: Callable[[int], int], first_episode: int = 0):
        env = getattr(env, "network", env)  # a SignalEnv's NetworkEnv
        self.env, self.seed_of_episode = env, seed_of_episode
        self.episode = first_episode
        self.obs: np.ndarray | None = None
        self.finished: list[dict] = []  # metrics of episodes ended since the shell last took them
        # asked before every decision (Actor.run sets it): True abandons the rollout (Interrupted)
        self.interrupt: Callable[[], bool] | None = None

    @property
    def at_boundary(self) -> bool:
        return self.obs is None

    def ensure_started(self) -> np.ndarray:
        if self.obs is None:
            self.obs, _ = self.env.reset(seed=self.seed_of_episode(self.episode))
        return self.obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        if self.interrupt is not None and self.interrupt():
            raise Interrupted
        self.ensure_started()
        obs, r, term, trunc, info = self.env.step(action)
        if term or trunc:
            self.finished.append({**info["episode_metrics"], "episode_index": self.episode,
                                  "sim_error": info.get("sim_error", "")})
            self.episode += 1
            self.obs = None
        else:
            self.obs = obs
        return obs, r, term, trunc, info


class Actor:
    """Process shell around a core: newest parameters in, gradients/transitions and reports out."""

    def __init__(self, cfg: Config, actor_id: int, core: ActorCore, runner: EpisodeRunner,
                 transport: ActorTransport, run_id: str | None, message_kind: str, incarnation: int | None = None,
                 config_hash: str = ""):
        self.cfg, self.actor_id, self.core, self.runner, self.transport = cfg, actor_id, core, runner, transport
        self.run_id = run_id  # None: a remote actor adopts the run id of the first parameters it sees
        self.config_hash = config_hash
        self.param_version = -1
        self.seq = 0
        self.incarnation = incarnation if incarnation is not None else new_incarnation()
        self.stopped = False
        self.steps = 0
        self._last_heartbeat = 0.0
        self._last_params = time.monotonic()
        self.learner_token: str | None = None  # the learner incarnation whose parameters we act with
        self.paused = False  # no parameters for transport.pause_after_seconds: wait, don't act
        self.send_timeouts = 0  # messages dropped because the learner's queue stayed full
        self.rejoins = 0  # times a restarted learner was joined
        self.kind = message_kind  # what the core's arrays are sent as (its Algo entry's message_kind)
        # a broadcast taken from the socket inside a rollout (_stop_due), and when: the next sync_params
        # uses it if nothing newer came, so looking for the stop never changes which parameters act
        self._held: Message | None = None
        self._held_at = 0.0
        self._next_look = 0.0
        self._should_stop: Callable[[], bool] = lambda: False  # run()'s

    def _message(self, kind: str, arrays: dict | None = None, meta: dict | None = None) -> Message:
        self.seq += 1
        meta = {**(meta or {}), "seq": self.seq, "incarnation": self.incarnation, "learner": self.learner_token}
        return Message(kind=kind, run_id=self.run_id, actor_id=self.actor_id,
                       param_version=self.param_version, meta=meta, arrays=arrays or {})

    def sync_params(self, timeout_ms: int = 0) -> bool:
        """Load the newest published parameters; True if they changed."""
        msg = self.transport.poll_params(0 if self._held is not None else timeout_ms)
        now = time.monotonic()
        received = now
        if msg is None and self._held is not None:  # nothing newer than what a look inside the rollout took
            msg, received = self._held, self._held_at
        self._held = None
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
        self._last_params = received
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
            self._send(self._message("heartbeat", meta={"steps_total": self.steps, "episode": self.runner.episode}))

    def _send(self, msg: Message) -> bool:
        """Queue msg for the learner. A queue that stays full for transport's send timeout means the
        learner is away (killed, restarting) or not keeping up: the message is dropped (it would be
        stale, and a restarted learner discards old work anyway) and the actor pauses until
        parameters come again, or exits after learner_timeout_seconds of silence, as sync_params
        decides. Before, the timeout killed the actor when a restart took longer than the timeout."""
        try:
            self.transport.send(msg)
            return True
        except TransportTimeout as e:
            if not self.paused:
                LOG.warning("actor %d: %s; dropping it and pausing until the learner is back", self.actor_id, e)
            self.paused = True
            self.send_timeouts += 1
            return False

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
        try:
            arrays, meta, steps = self.core.collect(self.runner)
        except Interrupted:  # the stop (or a dead parent) came inside the rollout: nobody would apply it
            self.sync_params()  # the held broadcast: its stop, its checks
            return 0
        self.steps += steps
        self._send(self._message(self.kind, arrays, {**meta, "steps": steps}))
        for ep in self.runner.finished:
            self._send(self._message("episode", meta=ep))
        self.runner.finished.clear()
        self.heartbeat()
        return steps

    def _stop_due(self) -> bool:
        """Between two decisions of a rollout (EpisodeRunner.interrupt, at most every
        STOP_POLL_SECONDS): has the learner broadcast its stop, or is `should_stop()` true? The
        broadcast taken is held for the next sync_params. A stop used to wait for the rollout's end,
        and was lost when the socket's queue was full meanwhile (a busy actor: the learner's PUB
        drops what a full subscriber cannot take), so the actor sat out the supervisor's grace."""
        now = time.monotonic()
        if now < self._next_look:
            return False
        self._next_look = now + STOP_POLL_SECONDS
        if self._should_stop():
            return True
        msg = self.transport.poll_params(0)
        if msg is not None:
            self._held, self._held_at = msg, now
        return self._held is not None and bool(self._held.meta.get("stop"))

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Act until the learner's stop or `should_stop()`; both are also looked for inside a
        rollout, which is then abandoned unsent."""
        self._should_stop = should_stop
        self.runner.interrupt = self._stop_due
        try:
            self.heartbeat(force=True)
            while not self.stopped and not should_stop():
                self.step()
        finally:
            self.runner.interrupt = None
