"""`dist-tlc bench scale`: synthetic actors against the real learner, over tcp on loopback.

The question: how many actors can one learner process serve before it stops keeping up, and
what gives out first (its loop, the parameter broadcast, the queues)?

- **The learner is the real one**: `wiring.make_learner` over a real `LearnerEndpoint` bound on
  127.0.0.1 and a real `RunDir` in a temporary directory, driven by the loop `run_distributed`
  runs: `learner.publish(force=True)`, then `Learner.step(timeout_ms=20)` inside
  `Learner.finishing()`. Only its `Supervisor` is left out (it starts SUMO actors); in its place
  the loop watches the synthetic actors' processes. The process is set up as the learner process
  is (one torch thread, glibc keeping freed memory).
- **The actors are synthetic**: no SUMO and no torch. A few spawned processes each host several
  threads; each thread is one actor and owns a real `ActorEndpoint` (PUSH to the learner, SUB
  on the "actors" parameter channel). It sends, at a set rate, a message built once at start by
  the algorithm's real actor core from random observations (A3C: one rollout's gradient, named
  and shaped like the model's parameters; Ape-X: one episode's transition batches, each frame
  sent once, n-step, with the actor's own initial priorities), with what the learner checks:
  seq and incarnation (duplicates, gaps), the learner incarnation of the newest parameters (A3C
  drops any other as `other_learner`) and the param_version of the newest parameters the thread
  held one period before the send, so staleness is real: a real actor syncs its parameters, spends
  its rollout (about one period when it is busy) and then sends, stamped with what it synced. They send no heartbeats or episode reports: only the
  supervisor reads liveness, and episodes would start evaluation requests.
- Why threads in a few processes: 64 actor processes on 2 cores would each import numpy and zmq
  and measure the scheduler more than the learner. A thread per actor still has one socket pair
  and one zmq context (one I/O thread) per actor, as a real actor has.

- **Forwarder mode** (`forwarder=True`, `--forwarder`): each synthetic actor process is one
  "host" that starts one `ParamForwarder` (XSUB/XPUB) connected to the learner, and its threads
  subscribe to that forwarder (`ActorEndpoint(plain_params=True)`), as a `--connect` group of
  actors does. The learner's PUB then has one peer per process, not per actor. Put every actor on
  one host with `processes=1`.
- **Learner broadcast bytes/s** = the encoded parameter message x broadcasts/s on the actors
  channel x the learner PUB's peers (the actors; with the forwarder the processes). The peers the
  learner's PUB itself counted (`LearnerEndpoint.param_peers`) are in every row beside it.
- **The bare loop**: for every actor count, right before its actors start, the same learner
  arithmetic without transport, for `bare_seconds`, in this process with the learner's torch
  thread setting (one thread), on a twin core built as `wiring.make_learner` builds the real one
  (the real learner's own counters are left alone). A3C: `on_message` of the canned gradient
  (the one the synthetic actors send, stamped with the twin's current version, so it is always
  applied): `assign_grads` and Adam's step. Ape-X: `update()` on a replay prefilled to
  `min_replay` as the real one is, with the config's batch (`max_replay_ratio` lifted on the twin,
  so that the figure is the arithmetic; the real learner keeps the config's). Efficiency: A3C
  applied/s / min(offered/s, bare/s) (the learner cannot apply more than arrives, nor more than
  its arithmetic allows); Ape-X updates/s / bare/s (its updates are not paced by arrivals). The
  rest, 1 - efficiency, is what receiving, decoding, bookkeeping, broadcasting and sharing the
  machine with the actors cost the learner.

Each actor count gets a fresh learner and fresh actor processes. The rates are taken over a
window that starts `warmup` seconds after every actor's first message reached the learner.
"""
from __future__ import annotations

import argparse
import copy
import gc
import math
import multiprocessing as mp
import os
import queue
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...host import available_memory, load_average, name_process, proc_status_bytes
from ...transport.messages import Message, encode
from ...transport.zmq_transport import (
    DATA_HWM,
    PARAM_HWM,
    ActorEndpoint,
    LearnerEndpoint,
    ParamForwarder,
    TransportTimeout,
)
from .util import bench_config, machine, write_json

# What one actor sends per second, from the 30-minute learning runs on the 2-core machine
# (docs/benchmarks.md, "Learning speed": 2 actors sharing 2 cores with the learner): A3C 637k
# decisions in 30 min (177 per actor and second), Ape-X 752k (209). An actor's message rate is
# this over its decisions per message (a rollout or a batch ends early at an episode's end).
DECISIONS_PER_ACTOR_S = {"a3c": 177.0, "apex": 209.0}
DEFAULT_CONFIG = {"a3c": "a3c_tuned", "apex": "apex_tuned"}
SERIAL_KEYS = ("frame_serials", "obs_refs", "next_obs_refs")  # Ape-X arrays that hold frame serials
SEND_TIMEOUT_MS = 1000  # a real actor waits 10 s and then dies; here a blocked send is counted and retried
JOIN_TIMEOUT_S = 30.0  # plus 0.25 s per actor: until every actor's first message has reached the learner
KNEE_SHARE = 0.9  # the knee: the first actor count whose ingested messages/s fall below this share of offered
MEMORY_SHARE = 0.5  # queues may fill at saturation: keep their worst case under this share of MemAvailable
PREFILL_ACTOR = 100_000  # the Ape-X replay's prefill stream (actor ids of synthetic actors are 0..n-1)


# ----------------------------------------------------------------- canned messages (built by the parent)
@dataclass
class Canned:
    """What every synthetic actor sends: one cycle of messages (A3C: one gradient; Ape-X: the
    batches of one episode), repeated. On each repetition the frame serials move on by
    `serial_span`, so they keep increasing and every reference stays valid, as a real actor's do."""

    kind: str
    messages: list[tuple[dict[str, np.ndarray], dict[str, Any]]]  # (arrays, meta) of one cycle
    serial_span: int = 0
    decisions_per_episode: int = 0

    def arrays_for(self, k: int) -> dict[str, np.ndarray]:
        arrays, _ = self.messages[k % len(self.messages)]
        shift = (k // len(self.messages)) * self.serial_span
        if not shift:
            return arrays
        return {**arrays, **{key: arrays[key] + shift for key in SERIAL_KEYS if key in arrays}}

    def meta_for(self, k: int) -> dict[str, Any]:
        return self.messages[k % len(self.messages)][1]

    @property
    def message_bytes(self) -> float:
        """Mean payload bytes of a message (the arrays; the JSON header is a few hundred bytes)."""
        return float(np.mean([sum(a.nbytes for a in arrays.values()) for arrays, _ in self.messages]))


class CannedEpisodes:
    """An `EpisodeStepper` without a simulation, for the real actor core to build its messages
    from: random observations of the configured shape and dtype, small negative rewards, and a
    time limit after `decisions` steps (how the paper scenario's episodes end)."""

    def __init__(self, observation: Any, n_agents: int, decisions: int, seed: int):
        self.rng = np.random.default_rng(seed)
        self.shape, self.dtype = (n_agents, *observation.shape), np.dtype(observation.dtype)
        self.n_agents, self.decisions = n_agents, decisions
        self.obs: np.ndarray | None = None
        self.t = 0
        self.episode = 0
        self.finished: list[dict] = []

    @property
    def at_boundary(self) -> bool:
        return self.obs is None

    def _draw(self) -> np.ndarray:
        if np.issubdtype(self.dtype, np.integer):
            return self.rng.integers(0, 256, self.shape, dtype=self.dtype)
        return self.rng.random(self.shape, dtype=np.float32).astype(self.dtype)

    def ensure_started(self) -> np.ndarray:
        if self.obs is None:
            self.obs, self.t = self._draw(), 0
        return self.obs

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        self.ensure_started()
        self.t += 1
        obs = self._draw()
        reward = -0.1 * self.rng.random(self.n_agents)
        truncated = self.t >= self.decisions
        if truncated:
            self.obs, self.episode = None, self.episode + 1
        else:
            self.obs = obs
        return obs, reward, False, truncated, {}


def build_canned(cfg: Any, seed: int = 0) -> tuple[Canned, int]:
    """(the canned messages of cfg's algorithm, the bytes of one parameter broadcast's arrays).

    The messages come from the algorithm's real actor core (`Algo.make_actor_core`, the network
    `build_policy` makes for the configured scenario, as `wiring.make_actor` builds them) acting
    on `CannedEpisodes`, so names, shapes, dtypes and meta are what a real actor sends."""
    import torch

    from ...algos import get_algo
    from ...algos.core import SignalSpecs
    from ...models import state_to_arrays
    from ...policy import build_policy, network_spec

    torch.manual_seed(seed)
    algo = get_algo(cfg.train.algo)
    observation, mask = network_spec(cfg)  # from the network file, as the learner does: no SUMO
    specs = SignalSpecs(observation, mask)
    model = build_policy(cfg, observation.shape, specs.n_actions, specs.n_agents)
    core = algo.make_actor_core(cfg, model, specs, 0, 1, seed)
    decisions = max(1, cfg.scenario.episode_seconds // cfg.env.delta_t)
    runner = CannedEpisodes(observation, specs.n_agents, decisions, seed)
    messages: list[tuple[dict[str, np.ndarray], dict[str, Any]]] = []
    first_serial = getattr(core, "next_serial", 0)
    while True:  # one message (A3C), or every batch of one episode (Ape-X: its serials then repeat shifted)
        arrays, meta, steps = core.collect(runner)
        messages.append((arrays, {**meta, "steps": steps}))  # what Actor.step sends
        if algo.message_kind != "transitions" or runner.at_boundary or len(messages) > decisions:
            break
    for arrays, _ in messages:
        for name, a in arrays.items():
            if a.dtype.kind == "f" and not np.isfinite(a).all():
                raise RuntimeError(f"the canned {algo.message_kind} array {name!r} is not finite; the learner would "
                                   "drop every message as non_finite")
    span = getattr(core, "next_serial", 0) - first_serial if algo.message_kind == "transitions" else 0
    param_bytes = sum(a.nbytes for a in state_to_arrays(model).values())
    return Canned(algo.message_kind, messages, span, decisions), param_bytes


def default_rate(cfg: Any) -> float:
    """Messages per second one actor sends: DECISIONS_PER_ACTOR_S over its decisions per message,
    counting that a rollout (A3C) or a batch (Ape-X) ends early at an episode's end."""
    per_message = cfg.a3c.rollout_steps if cfg.train.algo == "a3c" else cfg.apex.send_every
    episode = max(1, cfg.scenario.episode_seconds // cfg.env.delta_t)
    return DECISIONS_PER_ACTOR_S[cfg.train.algo] * math.ceil(episode / per_message) / episode


# ----------------------------------------------------------------- the synthetic actors (child processes)
class SyntheticActor(threading.Thread):
    """One actor: a real ActorEndpoint, the canned messages, a set rate, and the newest parameters'
    version and learner incarnation in every message (as `actor.Actor` stamps them)."""

    def __init__(self, actor_id: int, spec: dict[str, Any], canned: Canned, counts: Any, slot: int,
                 stop: threading.Event):
        super().__init__(name=f"synthetic-actor-{actor_id}", daemon=True)
        # counts: this process's shared array, [sent of each of its actors..., send timeouts of each...]
        self.actor_id, self.spec, self.canned = actor_id, spec, canned
        self.counts, self.slot, self.stop = counts, slot, stop
        self.rng = np.random.default_rng([spec["seed"], actor_id])
        self.param_version = -1  # the newest parameters received
        self.learner_token: str | None = None
        # what the next message is stamped with: the parameters held when its "rollout" began, one
        # period before it is sent, as a real actor syncs, spends its rollout, then sends
        self.rollout_version = -1
        self.rollout_token: str | None = None
        self.incarnation = (int(time.time() * 1000) + actor_id) % (1 << 40)
        self.seq = 0
        self.sent = self.send_timeouts = self.params_received = 0
        self.stopped_by_learner = False
        self.first_params_s: float | None = None
        self.dropped: dict[str, int] = {}
        self.error = ""

    def run(self) -> None:
        try:
            self._run()
        except Exception as e:  # reported to the parent, which fails the measurement with it
            self.error = f"{type(e).__name__}: {e}"

    def _take(self, msg: Message | None) -> None:
        if msg is None:
            return
        self.params_received += 1
        self.learner_token = msg.meta.get("learner")
        if msg.meta.get("stop"):
            self.stopped_by_learner = True
        if msg.arrays:
            self.param_version = msg.param_version

    def _message(self, k: int) -> Message:
        self.seq += 1
        meta = {**self.canned.meta_for(k), "seq": self.seq, "incarnation": self.incarnation,
                "learner": self.rollout_token}
        return Message(self.canned.kind, self.spec["run_id"], self.actor_id, self.rollout_version, meta,
                       self.canned.arrays_for(k))

    def _begin_rollout(self, ep: ActorEndpoint) -> None:
        """Actor.step's sync_params: drain, keep the newest, and stamp the next message with it."""
        self._take(ep.poll_params(0))
        self.rollout_version, self.rollout_token = self.param_version, self.learner_token

    def _run(self) -> None:
        t0 = time.monotonic()
        ep = ActorEndpoint(self.spec["run_id"], self.spec["data_address"], self.spec["param_address"],
                           send_timeout_ms=SEND_TIMEOUT_MS, sndhwm=self.spec["sndhwm"],
                           plain_params=self.spec.get("plain_params", False))
        try:
            while self.param_version < 0 and not self.stop.is_set():  # never send before the first parameters
                self._take(ep.poll_params(100))
            self.first_params_s = time.monotonic() - t0
            self._begin_rollout(ep)
            period = 1.0 / self.spec["rate"]
            next_t = time.monotonic() + self.rng.uniform(0.0, period)  # spread the actors' sends over a period
            k = 0
            while not self.stop.is_set() and not self.stopped_by_learner:
                wait = next_t - time.monotonic()
                if wait > 0:  # the "rollout": parameters are read only at its start, as Actor.step does
                    self.stop.wait(wait)
                now = time.monotonic()
                if now < next_t:
                    continue
                try:
                    ep.send(self._message(k))
                    k += 1
                    self.sent += 1
                    self.counts[self.slot] = self.sent
                except TransportTimeout:
                    self.seq -= 1  # not sent: the next message takes its number, so the learner sees no gap
                    self.send_timeouts += 1
                    self.counts[len(self.counts) // 2 + self.slot] = self.send_timeouts
                next_t = max(next_t + period, now)  # fell behind: send at once, but never in a burst
                self._begin_rollout(ep)
        finally:
            self.dropped = dict(ep.dropped)
            ep.close()

    def report(self) -> dict[str, Any]:
        return {"actor_id": self.actor_id, "sent": self.sent, "send_timeouts": self.send_timeouts,
                "params_received": self.params_received, "first_params_s": self.first_params_s,
                "stopped_by_learner": self.stopped_by_learner, "dropped": self.dropped, "error": self.error}


def actor_process_main(spec: dict[str, Any], canned: Canned, actor_ids: list[int], counts: Any, stop: Any,
                       results: Any) -> None:
    """Entry point of one process of synthetic actors: a thread per actor id, until `stop` is set,
    the learner broadcasts a stop, or the parent is gone; then one report per actor to `results`.
    With spec["forwarder"] the process is one host: one ParamForwarder to the learner, which its
    threads subscribe to instead of the learner."""
    name_process("dtlc-synth")  # tell them apart from real actors in ps/top
    forwarder = ParamForwarder(spec["param_address"]) if spec.get("forwarder") else None
    if forwarder is not None:  # as a --connect group: the host's actors share one subscription, on loopback
        spec = {**spec, "param_address": forwarder.address, "plain_params": True}
    try:
        halt = threading.Event()
        threads = [SyntheticActor(a, spec, canned, counts, i, halt) for i, a in enumerate(actor_ids)]
        for t in threads:
            t.start()
        while not stop.wait(0.5):
            if os.getppid() != spec["parent_pid"] or all(not t.is_alive() for t in threads):
                break
        halt.set()
        for t in threads:
            t.join(10)
    finally:
        if forwarder is not None:
            forwarder.close()
    results.put([t.report() for t in threads])


# ----------------------------------------------------------------- measuring (the learner's process)
def _proc_cpu_seconds(pid: int) -> float:
    """utime + stime of a process (all its threads) from /proc/PID/stat; 0 when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rpartition(")")[2].split()  # the name may hold spaces: split after it
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _machine_cpu() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine so far, from /proc/stat (idle and iowait are not busy)."""
    try:
        with open("/proc/stat") as f:
            ticks = [int(x) for x in f.readline().split()[1:]]
    except OSError:
        return 0.0, 0.0
    hz = os.sysconf("SC_CLK_TCK")
    total = sum(ticks[:8])  # user nice system idle iowait irq softirq steal (guest is inside user)
    return (total - ticks[3] - ticks[4]) / hz, total / hz


def _loopback_bytes() -> int:
    """Bytes sent over the loopback interface so far (every process on the machine), /proc/net/dev."""
    try:
        with open("/proc/net/dev") as f:
            for line in f:
                name, _, rest = line.partition(":")
                if name.strip() == "lo":
                    return int(rest.split()[8])  # transmit bytes
    except (OSError, IndexError, ValueError):
        pass
    return 0


class Probe:
    """Counts what the learner did, by wrapping `handle` of this one Learner and `publish` of this one
    endpoint (the classes are untouched): work messages handled per actor, the version lag of each
    (the learner's updates minus the message's param_version, at the moment it is handled: what
    the A3C core calls staleness), and parameter broadcasts per channel with their size."""

    def __init__(self, learner: Any, endpoint: LearnerEndpoint, kind: str):
        self.handled = 0
        self.by_actor: Counter[int] = Counter()
        self.lags: list[int] = []
        self.broadcasts: Counter[str] = Counter()
        self.param_message_bytes = 0
        handle, publish = learner.handle, endpoint.publish

        def counted_handle(msg: Message) -> None:
            if msg.kind == kind:
                self.handled += 1
                self.by_actor[msg.actor_id] += 1
                self.lags.append(learner.core.updates - msg.param_version)
            handle(msg)

        def counted_publish(msg: Message, channel: str = "actors") -> None:
            if not self.param_message_bytes:  # one encode more, once: the size of every broadcast (same model)
                self.param_message_bytes = sum(memoryview(f).nbytes for f in encode(msg))
            self.broadcasts[channel] += 1
            publish(msg, channel)

        learner.handle = counted_handle
        endpoint.publish = counted_publish


def _snapshot(learner: Any, endpoint: LearnerEndpoint, probe: Probe, procs: list[Any], counts: list[Any]) -> dict:
    core = learner.core
    busy, total = _machine_cpu()
    return {"t": time.monotonic(), "handled": probe.handled, "by_actor": Counter(probe.by_actor),
            "lags": len(probe.lags), "applied": sum(learner.contributions.values()), "updates": core.updates,
            "dropped": Counter(learner.dropped), "decode_dropped": Counter(endpoint.dropped),
            "seq_gaps": learner.seq_gaps, "skipped": getattr(getattr(core, "replay", None), "skipped", 0),
            "broadcasts": probe.broadcasts["actors"], "cpu": time.process_time(), "loop_cpu": time.thread_time(),
            "actors_cpu": sum(_proc_cpu_seconds(p.pid) for p in procs), "machine_busy": busy, "machine_total": total,
            "loopback": _loopback_bytes(), "sent": sum(sum(c[:len(c) // 2]) for c in counts),
            "send_timeouts": sum(sum(c[len(c) // 2:]) for c in counts)}


def _fit_sndhwm(n: int, message_bytes: float, param_bytes: int, avail: int, forwarders: int = 0) -> tuple[int, float]:
    """The synthetic actors' send queue depth (DATA_HWM, as a real actor's, or less) such that every
    queue full at once fits in MEMORY_SHARE of MemAvailable: per actor the learner's receive pipe
    (DATA_HWM messages), its own send queue and its parameter subscription (PARAM_HWM broadcasts),
    and per ParamForwarder its upstream subscription (PARAM_HWM broadcasts).
    Returns (depth, the worst case in bytes); depth 0 when not even a depth of 1 fits."""
    def worst(depth: int) -> float:
        return n * ((DATA_HWM + depth) * message_bytes + PARAM_HWM * param_bytes) + forwarders * PARAM_HWM * param_bytes
    budget = MEMORY_SHARE * avail if avail else float("inf")
    for depth in range(DATA_HWM, 0, -1):
        if worst(depth) <= budget:
            return depth, worst(depth)
    return 0, worst(1)


def _prefill(core: Any, cfg: Any, canned: Canned, run_id: str, full: bool = False) -> None:
    """Fill an Ape-X core's replay to min_replay through its own ingest, so updates start at once.
    `full`: until every slot of its frame ring has been written once (the transition ring is then
    full too), as in a run past its first minutes: no add() touches fresh memory any more."""
    replay = core.replay
    k = 0
    while len(replay) < cfg.apex.min_replay or (full and replay.frames_added < replay.frame_capacity):
        core.on_message(Message("transitions", run_id, PREFILL_ACTOR, 0, {}, canned.arrays_for(k)))
        k += 1


def bare_loop(cfg: Any, canned: Canned, seconds: float, run_id: str = "bare",
              full_replay: bool = False) -> dict[str, Any]:
    """The learner's arithmetic without transport, for `seconds` (after 2 untimed calls that make
    Adam's state and warm the allocator): A3C the canned gradient through a twin core's
    `on_message` (always at staleness 0, so always applied), Ape-X `update()` on a twin core whose
    replay is prefilled as the real one's. The twin is built as `wiring.make_learner` builds the
    learner's core; torch runs with whatever thread setting this process has (run_scale: one, as
    the learner). Returns {"bare_updates_per_s", "bare_calls", "bare_s", "bare_cpu_percent"}."""
    import torch  # noqa: F401  (the twin core is torch)

    from ...algos import get_algo
    from ...algos.core import SignalSpecs
    from ...learner import resolve_device
    from ...policy import build_policy, network_spec

    twin_cfg = copy.deepcopy(cfg)
    if canned.kind == "transitions":
        twin_cfg.apex.max_replay_ratio = 0  # the arithmetic, not the config's pacing
    algo = get_algo(twin_cfg.train.algo)
    observation, mask = network_spec(twin_cfg)
    specs = SignalSpecs(observation, mask)
    model = build_policy(twin_cfg, observation.shape, specs.n_actions, specs.n_agents)
    core = algo.make_learner_core(twin_cfg, model, specs, resolve_device(twin_cfg.train.device))
    if canned.kind == "transitions":
        _prefill(core, twin_cfg, canned, run_id, full_replay)

        def once() -> None:
            if not core.update():
                raise RuntimeError(f"the bare loop's Ape-X update() did nothing with {len(core.replay)} transitions "
                                   f"in its replay (min_replay {twin_cfg.apex.min_replay})")
    else:
        arrays, meta = canned.arrays_for(0), canned.meta_for(0)

        def once() -> None:
            why = core.on_message(Message(canned.kind, run_id, 0, core.updates, meta, arrays))
            if why is not None:
                raise RuntimeError(f"the bare loop's learner core dropped the canned {canned.kind} message: {why}")
            core.update()  # with a3c.accumulate, the step on a batch of this one gradient
    for _ in range(2):
        once()
    calls = 0
    cpu0, t0 = time.thread_time(), time.perf_counter()
    while calls < 3 or time.perf_counter() - t0 < seconds:
        once()
        calls += 1
    dt, cpu = time.perf_counter() - t0, time.thread_time() - cpu0
    return {"bare_updates_per_s": calls / dt, "bare_calls": calls, "bare_s": dt, "bare_cpu_percent": 100 * cpu / dt}


def efficiency(kind: str, row: dict[str, Any]) -> float | None:
    """The learner's rate over what its bare arithmetic allows. A3C (gradients): applied/s over
    min(offered/s, bare/s); Ape-X (transitions): updates/s over bare/s. None without a bare figure."""
    bare = row.get("bare_updates_per_s")
    if not bare:
        return None
    if kind == "gradients":
        return row["applied_per_s"] / min(row["offered_per_s"], bare)
    return row["updates_per_s"] / bare


def measure(cfg: Any, canned: Canned, param_bytes: int, n: int, rate: float, seconds: float, warmup: float,
            processes: int, seed: int, workdir: Path, forwarder: bool = False,
            bare_seconds: float = 0.0, full_replay: bool = False) -> dict[str, Any]:
    """One actor count: a fresh real learner, `n` synthetic actors in min(n, processes) processes
    (with `forwarder`, each process one host behind its own ParamForwarder), `seconds` of
    measurement after every actor has been heard and `warmup` has passed. With `bare_seconds`
    the bare loop runs first, just before the actors start."""
    from ... import wiring
    from ...rundir import RunDir

    hosts = min(n, processes)
    depth, worst = _fit_sndhwm(n, canned.message_bytes, param_bytes, available_memory(), hosts if forwarder else 0)
    if depth == 0:
        return {"actors": n, "skipped": f"the queues of {n} actors could hold {worst / 2**30:.1f} GiB at saturation, "
                                         f"more than {MEMORY_SHARE:.0%} of MemAvailable"}
    rd = RunDir(workdir / f"{cfg.train.algo}_{n}")
    rd.write_config(cfg)
    run_id = f"scale-{cfg.train.algo}-{n}"
    endpoint = LearnerEndpoint(run_id, "127.0.0.1", 0, 0)
    ctx = mp.get_context("spawn")  # not the fork server: a synthetic actor has no torch (it would preload it)
    procs: list[Any] = []
    counts: list[Any] = []  # per process: its actors' messages sent, then their send timeouts
    stop = ctx.Event()
    results = ctx.Queue()
    try:
        learner = wiring.make_learner(cfg, endpoint, rd, run_id, echo=False)
        if canned.kind == "transitions":  # updates start at min_replay: fill it first, through the core's own ingest
            _prefill(learner.core, cfg, canned, run_id, full_replay)
        bare = bare_loop(cfg, canned, bare_seconds, run_id, full_replay) if bare_seconds > 0 else {}
        probe = Probe(learner, endpoint, canned.kind)
        spec = {"run_id": run_id, "data_address": endpoint.data_address, "param_address": endpoint.param_address,
                "rate": rate, "sndhwm": depth, "seed": seed, "parent_pid": os.getpid(), "forwarder": forwarder}
        groups = [list(range(n))[i::hosts] for i in range(hosts)]
        for ids in groups:
            slots = ctx.Array("q", 2 * len(ids), lock=False)  # each thread writes its own slots: no lock needed
            proc = ctx.Process(target=actor_process_main, args=(spec, canned, ids, slots, stop, results),
                               name=f"dist_tlc-synthetic-{ids[0]}", daemon=True)
            proc.start()
            procs.append(proc)
            counts.append(slots)
        t_start = time.monotonic()
        join_deadline = t_start + JOIN_TIMEOUT_S + 0.25 * n
        state, until, joined_s, a, b = "join", 0.0, 0.0, None, None
        core_metrics: dict[str, float] = {}
        learner_rss = actors_rss = 0
        endpoint_peers: int | None = None
        last_check = t_start
        learner.publish(force=True)
        with learner.finishing():  # as run_distributed: a final checkpoint and the stop broadcast at the end
            while learner.step(timeout_ms=20):
                now = time.monotonic()
                if now - last_check >= 1.0:  # the supervisor's place: a synthetic actor process must not die
                    last_check = now
                    dead = [p for p in procs if not p.is_alive()]
                    if dead:  # its actors all failed (their errors are in its report) or it was killed
                        raise RuntimeError(f"synthetic actor process {dead[0].name} exited with code "
                                           f"{dead[0].exitcode}{_first_error(results)}")
                if state == "join":
                    if len(probe.by_actor) >= n:
                        state, until, joined_s = "warmup", now + warmup, now - t_start
                    elif now > join_deadline:
                        missing = sorted(set(range(n)) - set(probe.by_actor))
                        raise RuntimeError(f"{len(missing)} of {n} synthetic actors sent nothing the learner took within "
                                           f"{join_deadline - t_start:.0f} s (first missing: {missing[:8]}); "
                                           f"learner drops so far: {dict(learner.dropped)}, decode drops "
                                           f"{dict(endpoint.dropped)}")
                elif state == "warmup" and now >= until:
                    a = _snapshot(learner, endpoint, probe, procs, counts)
                    state, until = "window", now + seconds
                elif state == "window" and now >= until:
                    b = _snapshot(learner, endpoint, probe, procs, counts)
                    core_metrics = learner.core.metrics()
                    # the learner's own count of parameter subscribers, where the endpoint keeps one
                    endpoint_peers = endpoint.param_peers() if hasattr(endpoint, "param_peers") else None
                    learner_rss = proc_status_bytes("VmRSS") or 0
                    actors_rss = sum(proc_status_bytes("VmRSS", p.pid) or 0 for p in procs)
                    break
        if b is None:
            raise RuntimeError("the learner's loop ended before the measurement window did (a budget in the config?)")
        stop.set()
        reports: list[dict[str, Any]] = []
        for _ in procs:
            try:
                reports += results.get(timeout=20)
            except queue.Empty:  # a process that did not report: its actors' own figures are missing
                break
        for p in procs:
            p.join(5)
        errors = [r for r in reports if r["error"]]
        if errors:
            raise RuntimeError(f"synthetic actor {errors[0]['actor_id']} failed: {errors[0]['error']}")
        if len(reports) < n:
            raise RuntimeError(f"only {len(reports)} of {n} synthetic actors reported back after the stop")
    finally:
        stop.set()
        for p in procs:
            if p.is_alive():
                p.kill()
                p.join(2)
        endpoint.close()
    row = _row(n, rate, len(procs), depth, worst, canned, probe, a, b, joined_s, reports, core_metrics,
               learner_rss, actors_rss, endpoint_peers, forwarder)
    row.update(bare)
    row["efficiency"] = efficiency(canned.kind, row)
    return row


def _first_error(results: Any) -> str:
    """'; actor N: error' from the reports already sent by synthetic actor processes, or ''."""
    try:
        while True:
            for r in results.get(timeout=1.0):
                if r["error"]:
                    return f"; actor {r['actor_id']}: {r['error']}"
    except queue.Empty:
        return ""


def _delta(b: Counter, a: Counter) -> dict[str, int]:
    return {k: v for k, v in ((k, b[k] - a.get(k, 0)) for k in b) if v}


def _row(n: int, rate: float, processes: int, depth: int, worst: float, canned: Canned, probe: Probe,
         a: dict, b: dict, joined_s: float, reports: list[dict], core_metrics: dict, learner_rss: int, actors_rss: int,
         endpoint_peers: int | None, forwarder: bool = False) -> dict[str, Any]:
    dt = b["t"] - a["t"]
    subscribers = processes if forwarder else n  # the learner PUB's peers: a forwarder per host, or every actor
    lags = probe.lags[a["lags"]:b["lags"]]
    dropped = _delta(b["dropped"], a["dropped"])  # the learner's books hold the transport's (decode) drops too
    window_by_actor = [b["by_actor"][i] - a["by_actor"].get(i, 0) for i in range(n)]
    broadcasts_per_s = (b["broadcasts"] - a["broadcasts"]) / dt
    row = {
        "actors": n, "processes": processes, "rate_per_actor": rate, "offered_per_s": n * rate,
        "sent_per_s": (b["sent"] - a["sent"]) / dt,
        "ingested_per_s": (b["handled"] - a["handled"]) / dt,
        "applied_per_s": (b["applied"] - a["applied"]) / dt,
        "updates_per_s": (b["updates"] - a["updates"]) / dt,
        "staleness_mean": float(np.mean(lags)) if lags else None,
        "staleness_max": int(np.max(lags)) if lags else None,
        # the A3C core's own figures: its last 200 applied gradients (absent for Ape-X, whose data is off-policy)
        "learner_staleness_mean": core_metrics.get("train/staleness_mean"),
        "learner_staleness_max": core_metrics.get("train/staleness_max"),
        # a3c.late_gradients = "scale": the mean factor of its last 200 applied gradients (1: none late)
        "learner_late_weight_mean": core_metrics.get("train/late_weight_mean"),
        "dropped": dropped, "dropped_stale": dropped.get("stale", 0),
        "dropped_bad": sum(v for k, v in dropped.items() if k != "stale"),
        "seq_gaps": b["seq_gaps"] - a["seq_gaps"], "replay_skipped": b["skipped"] - a["skipped"],
        "send_timeouts": b["send_timeouts"] - a["send_timeouts"],
        "actors_heard_in_window": sum(1 for c in window_by_actor if c > 0),
        "ingested_per_actor_min": min(window_by_actor), "ingested_per_actor_max": max(window_by_actor),
        "learner_cpu_percent": 100 * (b["cpu"] - a["cpu"]) / dt,
        "learner_loop_cpu_percent": 100 * (b["loop_cpu"] - a["loop_cpu"]) / dt,
        "actors_cpu_cores": (b["actors_cpu"] - a["actors_cpu"]) / dt,
        "machine_cpu_busy_cores": (b["machine_busy"] - a["machine_busy"]) / dt,
        "broadcasts_per_s": broadcasts_per_s, "param_message_bytes": probe.param_message_bytes,
        "forwarder": forwarder, "subscribers": subscribers, "subscribers_seen_by_learner": endpoint_peers,
        "learner_param_peers": endpoint_peers,
        "broadcast_bytes_per_s": probe.param_message_bytes * broadcasts_per_s * subscribers,
        "broadcast_bytes_per_update": (probe.param_message_bytes * broadcasts_per_s * subscribers
                                       / ((b["updates"] - a["updates"]) / dt) if b["updates"] > a["updates"] else None),
        "message_bytes": canned.message_bytes,
        "ingested_bytes_per_s": canned.message_bytes * (b["handled"] - a["handled"]) / dt,
        "loopback_bytes_per_s": (b["loopback"] - a["loopback"]) / dt,
        # what the PUB got onto loopback (it drops for subscribers whose queue is full): all loopback bytes
        # less the messages ingested; an estimate that holds while nothing else on the machine uses loopback
        "broadcast_delivered_bytes_per_s_estimate": max(0.0, (b["loopback"] - a["loopback"]) / dt
                                                        - canned.message_bytes * (b["handled"] - a["handled"]) / dt),
        "window_s": dt, "join_s": joined_s, "sndhwm": depth, "queue_worst_case_bytes": worst,
        "learner_rss_mib": learner_rss / 2**20, "actors_rss_mib": actors_rss / 2**20,
        "params_received_per_actor_mean": float(np.mean([r["params_received"] for r in reports])) if reports else None,
        "first_params_s_max": max((r["first_params_s"] or 0.0) for r in reports) if reports else None,
        "actor_reports": len(reports), "load_average_after": load_average(),
    }
    return row


def knee(rows: list[dict[str, Any]], key: str = "ingested_per_s") -> int | None:
    """The first actor count whose `key` (ingested messages/s; or applied_per_s: ingested and not
    dropped) falls below KNEE_SHARE of offered, or None."""
    for r in rows:
        if "skipped" not in r and r[key] < KNEE_SHARE * r["offered_per_s"]:
            return r["actors"]
    return None


# ----------------------------------------------------------------- the whole sweep
HEADER = (f"{'actors':>6} {'offered/s':>9} {'sent/s':>8} {'ingest/s':>8} {'applied/s':>9} {'updates/s':>9} "
          f"{'stale mean/max':>14} {'drops':>12} {'learner CPU%':>12} {'actors CPU':>10} {'bcast/s':>7} "
          f"{'bcast MB/s':>10} {'peers':>5} {'lo MB/s':>8} {'bare/s':>7} {'eff':>5}")


def format_row(r: dict[str, Any]) -> str:
    if "skipped" in r:
        return f"{r['actors']:>6} skipped: {r['skipped']}"
    stale = ("-" if r["staleness_mean"] is None else f"{r['staleness_mean']:.1f}/{r['staleness_max']}")
    drops = f"{r['dropped_stale']} st, {r['dropped_bad']} bad"
    cpu = f"{r['learner_loop_cpu_percent']:.0f}/{r['learner_cpu_percent']:.0f}"
    return (f"{r['actors']:>6} {r['offered_per_s']:>9.1f} {r['sent_per_s']:>8.1f} {r['ingested_per_s']:>8.1f} "
            f"{r['applied_per_s']:>9.1f} {r['updates_per_s']:>9.1f} {stale:>14} {drops:>12} {cpu:>12} "
            f"{r['actors_cpu_cores']:>10.2f} {r['broadcasts_per_s']:>7.1f} {r['broadcast_bytes_per_s'] / 1e6:>10.0f} "
            f"{_text(r.get('learner_param_peers'), 'd'):>5} {r['loopback_bytes_per_s'] / 1e6:>8.0f} "
            f"{_text(r.get('bare_updates_per_s'), '.1f'):>7} {_text(r.get('efficiency'), '.2f'):>5}")


def _text(x: float | None, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def sweep_config(algo: str, config: str | None, seed: int, runs_dir: str,
                 overrides: dict[str, Any] | None = None) -> Any:
    """The config of one algorithm's sweep: --config (default its tuned config) with --set's
    `overrides` and train.algo set, no evaluation (no episodes arrive), no TensorBoard sink and no
    budget (the sweep stops it)."""
    return bench_config(config or DEFAULT_CONFIG[algo], seed, {
        **(overrides or {}), "train.algo": algo, "train.tensorboard": "false", "train.max_minutes": 0, "train.max_steps": 0,
        "train.runs_dir": runs_dir})


def run_scale(algos: list[str], config: str | None, actors: list[int], rate: float | None, seconds: float,
              warmup: float, processes: int, seed: int = 0, echo: bool = True, forwarder: bool = False,
              bare_seconds: float = 0.0, overrides: dict[str, Any] | None = None,
              full_replay: bool = False) -> dict[str, Any]:
    """Every algorithm of `algos`, every count of `actors`, one after the other; a table row per
    count as it is measured (with `bare_seconds`, the bare loop just before each count's actors
    start; with `forwarder`, a ParamForwarder per actor process; with `full_replay`, the Ape-X
    replays, the learner's and the bare twin's, filled to capacity first: the steady state of a
    long run, where ingest no longer touches fresh pages of the frame ring). Returns {algo:
    {config, rate, ..., rows, knee}}."""
    if processes < 1:
        raise ValueError(f"processes must be >= 1, got {processes}")
    if bare_seconds < 0:
        raise ValueError(f"bare_seconds must be >= 0 (0: no bare loop), got {bare_seconds}")
    import tempfile

    import torch

    from ... import wiring

    torch.set_num_threads(1)  # as run_distributed sets up the learner process
    wiring._keep_freed_memory()  # likewise (glibc keeps freed memory; DIST_TLC_MALLOPT=0 turns it off)
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="dist_tlc_bench_scale_") as tmp:
        for algo in algos:
            cfg = sweep_config(algo, config, seed, tmp, overrides)
            canned, param_bytes = build_canned(cfg, seed)
            r = rate if rate is not None else default_rate(cfg)
            res: dict[str, Any] = {
                "config": config or DEFAULT_CONFIG[algo], "rate_per_actor": r, "rate_is_default": rate is None,
                "message_kind": canned.kind, "message_bytes": canned.message_bytes,
                "messages_per_cycle": len(canned.messages), "param_bytes": param_bytes,
                "publish_every": cfg.train.publish_every, "decisions_per_episode": canned.decisions_per_episode,
                "forwarder": forwarder, "bare_seconds": bare_seconds, "overrides": dict(overrides or {}),
                "full_replay": full_replay,
                "bare_measured": "per actor count, just before its actors start, on a twin core" if bare_seconds > 0
                                 else "not measured",
                "rows": []}
            if echo:
                what = {"gradients": "gradient messages", "transitions": "transition batches"}.get(canned.kind, canned.kind)
                print(f"{algo}: config {res['config']}, {r:.2f} {what}/s per actor "
                      f"({canned.message_bytes / 1e6:.2f} MB each), parameters {param_bytes / 1e6:.2f} MB per broadcast "
                      f"(publish_every {cfg.train.publish_every}, and every {1.0:g} s); {seconds:g} s per count after "
                      f"{warmup:g} s of warm-up", flush=True)
                procs = f"up to {processes} actor processes" if processes > 1 else "one actor process"
                hosts = (f"{procs}, each one host with a ParamForwarder (learner peers: the processes)" if forwarder
                         else f"{procs}, a parameter subscription per actor (learner peers: the actors)")
                bare_what = (f"bare loop {bare_seconds:g} s per count; eff = "
                             + ("applied/s / min(offered/s, bare/s)" if canned.kind == "gradients" else
                                "updates/s / bare/s") if bare_seconds > 0 else "no bare loop")
                full = "; replays filled to capacity first (full_replay)" if full_replay and canned.kind == "transitions" else ""
                print(f"  {hosts}; {bare_what}{full}", flush=True)
                print("  " + HEADER, flush=True)
            for n in actors:
                row = measure(cfg, canned, param_bytes, n, r, seconds, warmup, processes, seed, Path(tmp),
                              forwarder, bare_seconds, full_replay)
                gc.collect()  # the last learner (a reference cycle through Probe's wrappers) and its replay
                res["rows"].append(row)
                if echo:
                    print("  " + format_row(row), flush=True)
            res["knee"] = knee(res["rows"])
            res["knee_applied"] = knee(res["rows"], "applied_per_s")
            done = [x for x in res["rows"] if "skipped" not in x]
            if done:
                best = max(done, key=lambda x: x["updates_per_s"])
                res["peak_updates_per_s"], res["peak_updates_at_actors"] = best["updates_per_s"], best["actors"]
            if echo:
                print(f"  {knee_text(res)}", flush=True)
            out[algo] = res
    return out


def knee_text(res: dict[str, Any]) -> str:
    """'knee: ...' lines: where ingest falls behind what is offered, and where applying does."""
    done = [r for r in res["rows"] if "skipped" not in r]
    most = max((r["actors"] for r in done), default=0)
    lines = []
    for key, what in (("knee", "ingested"), ("knee_applied", "applied")):
        k = res.get(key)
        if k is None:
            lines.append(f"knee ({what}): none up to {most} actors ({what} stayed >= {KNEE_SHARE:.0%} of offered)")
            continue
        r = next(r for r in done if r["actors"] == k)
        lines.append(f"knee ({what}): {k} actors ({what} {r[what + '_per_s']:.1f}/s of {r['offered_per_s']:.1f}/s "
                     f"offered, {100 * r[what + '_per_s'] / r['offered_per_s']:.0f}%; sent {r['sent_per_s']:.1f}/s)")
    if "peak_updates_per_s" in res:
        lines.append(f"peak: {res['peak_updates_per_s']:.1f} updates/s at {res['peak_updates_at_actors']} actors")
    return "\n  ".join(lines)


def plot(results: dict[str, Any], path: Path) -> str:
    """Messages/s (offered, ingested), updates/s and the bare loop's updates/s against actor count
    (log2 x axis), one panel per algorithm; below each, the learner's broadcast MB/s (with its
    parameter peers) and the efficiency. Returns '' or why nothing was drawn."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "matplotlib is not installed (pip install matplotlib)"
    algos = [a for a in results if any("skipped" not in r for r in results[a]["rows"])]
    if not algos:
        return "no measured rows"
    fig, axes = plt.subplots(2, len(algos), figsize=(6 * len(algos), 7.6), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2]})
    for ax, low, algo in zip(axes[0], axes[1], algos):
        rows = [r for r in results[algo]["rows"] if "skipped" not in r]
        x = [r["actors"] for r in rows]
        ax.plot(x, [r["offered_per_s"] for r in rows], "k--", label="offered messages/s")
        ax.plot(x, [r["sent_per_s"] for r in rows], "x-.", color="gray", label="sent messages/s")
        ax.plot(x, [r["ingested_per_s"] for r in rows], "o-", label="ingested messages/s")
        ax.plot(x, [r["applied_per_s"] for r in rows], "s:", label="applied messages/s")
        ax.plot(x, [r["updates_per_s"] for r in rows], "^-", label="updates/s")
        bare = [(r["actors"], r["bare_updates_per_s"]) for r in rows if r.get("bare_updates_per_s")]
        if bare:
            ax.plot(*zip(*bare), "v--", color="purple", alpha=0.7, label="bare-loop updates/s")
        for key, what, style in (("knee", "ingested", "-"), ("knee_applied", "applied", ":")):
            if results[algo].get(key) is not None:
                ax.axvline(results[algo][key], color="r", alpha=0.5, linestyle=style,
                           label=f"knee, {what} ({results[algo][key]} actors)")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xticks(x, [str(v) for v in x])
        ax.set_xlabel("synthetic actors")
        ax.set_ylabel("per second")
        ax.set_title(f"{algo}: {results[algo]['rate_per_actor']:.1f} msg/s per actor ({results[algo]['config']})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        _plot_broadcast(low, results[algo], rows, x)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return ""


def _plot_broadcast(ax: Any, res: dict[str, Any], rows: list[dict[str, Any]], x: list[int]) -> None:
    """The lower panel: learner broadcast MB/s (each point labelled with the learner's parameter
    peers) and, on the right axis, the efficiency against the bare loop with KNEE_SHARE marked."""
    mbs = [r["broadcast_bytes_per_s"] / 1e6 for r in rows]
    ax.plot(x, mbs, "o-", color="tab:green", label="learner broadcast MB/s")
    for xi, yi, r in zip(x, mbs, rows):
        if r.get("learner_param_peers") is not None:
            ax.annotate(f"{r['learner_param_peers']}", (xi, yi), textcoords="offset points", xytext=(0, 5),
                        ha="center", fontsize=7, color="tab:green")
    ax.set_xscale("log", base=2)
    ax.set_xticks(x, [str(v) for v in x])
    ax.set_xlabel("synthetic actors")
    ax.set_ylabel("MB/s (labels: learner param peers)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.set_title("forwarder per process" if res.get("forwarder") else "a parameter subscription per actor",
                 fontsize=9)
    eff = [(r["actors"], r["efficiency"]) for r in rows if r.get("efficiency") is not None]
    if eff:
        right = ax.twinx()
        right.plot(*zip(*eff), "d:", color="tab:red", label="efficiency vs bare loop")
        right.axhline(KNEE_SHARE, color="tab:red", alpha=0.3)
        right.set_ylim(0, max(1.2, max(e for _, e in eff) * 1.1))
        right.set_ylabel("efficiency", color="tab:red")
        lines = ax.get_legend_handles_labels()
        more = right.get_legend_handles_labels()
        ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="lower left")
    else:
        ax.legend(fontsize=8, loc="lower left")


def cmd_scale(args: argparse.Namespace) -> int:
    """`dist-tlc bench scale`: the sweep of every --algo, its table, --json and --plot."""
    from ...config import ConfigError, parse_overrides
    algos = ["a3c", "apex"] if args.algo == "both" else [args.algo]
    try:  # a bad --config or --set is one error line before anything starts, not a traceback after the first sweep
        overrides = parse_overrides(args.set)
        for algo in algos:
            sweep_config(algo, args.config, args.seed, "runs", overrides)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    results: dict[str, Any] = {"command": " ".join(sys.argv), "machine": machine(), "actors": args.actors,
                               "seconds": args.seconds, "warmup_s": args.warmup, "processes": args.processes,
                               "forwarder": args.forwarder, "bare_seconds": args.bare_seconds,
                               "full_replay": getattr(args, "full_replay", False),
                               "broadcast_bytes_formula": "param_message_bytes (encoded frames of one broadcast) x "
                                                          "broadcasts/s on the actors channel x subscribers (the "
                                                          "learner PUB's peers: the actors, or with --forwarder the "
                                                          "actor processes)",
                               "efficiency_formula": "a3c: applied/s / min(offered/s, bare/s); apex: updates/s / "
                                                     "bare/s (bare: the learner core's arithmetic alone, no transport)"}
    results["algos"] = run_scale(algos, args.config, args.actors, args.rate, args.seconds, args.warmup,
                                 args.processes, args.seed, forwarder=args.forwarder, bare_seconds=args.bare_seconds,
                                 overrides=overrides, full_replay=getattr(args, "full_replay", False))
    results["load_average_end"] = load_average()
    write_json(args, results)
    if args.plot:
        why = plot(results["algos"], args.plot)
        print(f"plot: {args.plot}" if not why else f"no plot: {why}")
    return 0
