"""Build one run from a config, and wire it either in one process (debug) or as processes.

The graph, edge by edge:
  actor i  --gradients | transitions, episode reports, heartbeats-->  learner   (PUSH -> PULL)
  learner  --parameters (version, eval request, stop)-->  actors, evaluators    (PUB -> SUB)
  evaluator k --evaluation rows-->  learner                                     (PUSH -> PULL)
  learner  --> run directory (config, metrics.csv, episodes.csv, eval.csv, checkpoints, log)
`run_debug` is literally the same objects on one loop over an in-process transport that still
encodes and decodes every message; `run_distributed` puts each actor (and each evaluator) in its
own process (dist_tlc.procs: forked from the fork server) with its own libsumo, and supervises them
from the learner's process.
"""
from __future__ import annotations

import contextlib
import itertools
import logging
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import tomllib
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import torch

from .actor import Actor, EpisodeRunner, train_seed
from .algos import get_algo
from . import procs
from .config import Config, from_dict, merge_for_resume
from .evaluator import Evaluator
from .events import EVALUATOR_ID, LEARNER_PROCESS, evaluator_id, evaluator_index, is_evaluator, process_name
from .host import code_version, name_process
from .learner import ForSupervisor, Learner, resolve_device
from .algos.core import SignalSpecs
from .policy import build_policy, network_spec
from .rundir import RestoreError, RunDir, RunDirError
from .transport import ActorEndpoint, ClientKeys, InProcHub, LearnerEndpoint, ParamForwarder, ServerKeys
from .transport.messages import (DEFAULT_LIMITS, ActorTransport, ArraySpec, KindLimit, LearnerTransport,
                                 evaluator_channel, learner_limits, new_incarnation)

# ----------------------------------------------------------------- builders
def env_specs(env: Any) -> SignalSpecs:
    net = getattr(env, "network", env)
    return SignalSpecs(net.observations[0], net.action_mask)


def make_actor(cfg: Config, actor_id: int, transport: ActorTransport, run_id: str | None, first_episode: int = 0,
               env: Any = None, n_actors: int | None = None, incarnation: int | None = None) -> Actor:
    """incarnation: the number its messages carry (the supervisor's, binding them to this process);
    None: one the actor draws itself."""
    if env is None:
        from .env import make_network_env  # libsumo is imported only by processes that simulate
        env = make_network_env(cfg)
    algo = get_algo(cfg.train.algo)
    specs = env_specs(env)
    model = build_policy(cfg, specs.observation.shape, specs.n_actions, specs.n_agents)
    seed = int(np.random.default_rng([cfg.train.seed, actor_id, 7]).integers(1 << 31))
    core = algo.make_actor_core(cfg, model, specs, actor_id, n_actors or cfg.train.workers, seed)
    runner = EpisodeRunner(env, lambda k: train_seed(cfg.train.seed, actor_id, k, cfg.train.eval_seed), first_episode)
    return Actor(cfg, actor_id, core, runner, transport, run_id, algo.message_kind, incarnation=incarnation,
                 config_hash=cfg.fingerprint())


def make_learner(cfg: Config, transport: LearnerTransport, rundir: RunDir, run_id: str,
                 resume: dict[str, Any] | None = None, echo: bool = True, evaluators: int | None = None) -> Learner:
    algo = get_algo(cfg.train.algo)
    observation, mask = network_spec(cfg)  # from the network file: the learner starts no simulation
    specs = SignalSpecs(observation, mask)
    model = build_policy(cfg, observation.shape, specs.n_actions, specs.n_agents)
    core = algo.make_learner_core(cfg, model, specs, resolve_device(cfg.train.device))
    return Learner(cfg, algo, core, transport, rundir, run_id, resume=resume, echo=echo, evaluators=evaluators)


def message_limits(cfg: Config) -> dict[str, KindLimit]:
    """What the learner's transport accepts of each kind in this run (messages.learner_limits): the
    algorithm's message layout (Algo.message_arrays) for this network and these signals. The
    network built for its shapes draws its initial weights from a forked RNG: the run's own
    stream (the learner's initial weights) is untouched."""
    algo = get_algo(cfg.train.algo)
    if algo.message_arrays is None:
        return dict(DEFAULT_LIMITS)
    observation, mask = network_spec(cfg)
    specs = SignalSpecs(observation, mask)
    with torch.random.fork_rng(devices=[]):  # (torch's meta device would do, but takes seconds to warm up)
        model = build_policy(cfg, observation.shape, specs.n_actions, specs.n_agents)
    arrays, array_bytes = algo.message_arrays(cfg, model, specs)
    return learner_limits(algo.message_kind, {name: ArraySpec(*a) for name, a in arrays.items()}, array_bytes,
                          specs.n_agents, cfg.train.eval_episodes)


@dataclass
class Resume:
    """What a resumed run continues from (open_run): the newest checkpoint that reads and belongs
    to the folder's run, and the older ones, each read and checked only if the one after it does not
    restore. A bare state dict (tests, tools) is a Resume with no fallback."""
    state: dict[str, Any]
    path: Path | None = None
    older: Iterator[tuple[dict[str, Any], Path]] = field(default_factory=lambda: iter(()))


def _as_resume(resume: "Resume | dict[str, Any] | None") -> Resume | None:
    return Resume(resume) if isinstance(resume, dict) else resume


def _restored_learner(build: Callable[[dict[str, Any] | None], Learner], rundir: RunDir,
                      resume: Resume | None) -> Learner:
    """build(state) -> the learner. Resuming, the newest checkpoint first: one that reads but does
    not restore (RestoreError: a state_dict that does not fit the model, a counter missing) falls
    back to the previous one with a log line, as one that does not read does. Then the CSVs are
    rolled back to the rows the checkpoint had (the later ones go to <table>.rolled_back.csv) and
    the resume is logged and recorded (events: resume)."""
    if resume is None:
        return build(None)
    for state, path in itertools.chain([(resume.state, resume.path)], resume.older):
        name = path.name if path is not None else "the given checkpoint"
        try:
            learner = build(state)
        except RestoreError as e:
            rundir.log(f"checkpoint {name} does not restore ({e}); trying the previous one")
            continue
        moved = rundir.roll_back_tables(state["tables"], name) if "tables" in state else None
        c = state["counters"]
        after = f", an emergency checkpoint written after: {state['emergency']}" if state.get("emergency") else ""
        back = (f"; rows written after it moved to *.rolled_back.csv: {moved}" if moved else
                "; its CSV rows were not counted (an older checkpoint): rows after it are kept" if moved is None else "")
        rundir.log(f"resuming from {name}: {c['steps']} steps, {c['updates']} updates{after}{back}")
        rundir.event("resume", checkpoint=name, steps=c["steps"], updates=c["updates"], rolled_back=moved or {})
        return learner
    raise RunDirError(f"--resume {rundir.path}: no checkpoint there restores (log.txt says why for each); "
                      "nothing was changed")


def _run_id(rundir: RunDir, resume: Resume | None) -> str:
    """The resumed checkpoint's run id, or the folder's (run.json, written by open_run), or a new one."""
    if resume is not None:
        return resume.state["run_id"]
    run_id = rundir.run_id() or uuid.uuid4().hex[:12]
    rundir.record_run_id(run_id)
    return run_id


@contextlib.contextmanager
def _stop_on_signals(learner: Learner) -> Iterator[None]:
    """SIGTERM (scancel, docker stop, systemd, a preemption) and SIGINT (Ctrl-C) end the run the
    same way: the learner stops after its current step, writes a final checkpoint and a `done`
    event (why: signal), and its children are stopped. A second signal raises KeyboardInterrupt at
    once (learner.finishing's path). A signal the process was started ignoring (nohup, a background
    job's SIGINT) stays ignored; outside the main thread (no handlers there) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if learner.stopped_by:  # asked once already: stop now
            raise KeyboardInterrupt
        learner.request_stop(signal.Signals(signum).name)

    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    for s, h in previous.items():
        if h is not signal.SIG_IGN:
            signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _seed_everything(seed: int) -> None:
    torch.manual_seed(seed)
    np.random.seed(seed % (1 << 32))


# ----------------------------------------------------------------- debug: one process
def _warm_start(cfg: Config, learner: Learner, rundir: RunDir, resume: Resume | None, workers: int,
                echo: bool) -> bool:
    """warm_start.teacher on a fresh run: record the teacher (in `workers` processes; 0: in this one,
    before any other simulation of the process) and train the learner's network on it before its
    first parameters go out (dist_tlc/warmstart.py). A resumed run continues from its checkpoint, and
    its imitation anchor (warm_start.keep_weight) from the checkpoint's state: the teacher's episodes
    are recorded again (warmstart.resume_anchor). True when a fresh warm start ran (its epoch 0 is due)."""
    if not cfg.warm_start.teacher:
        return False
    if resume is not None and learner.restored_anchor is None:
        if cfg.warm_start.keep_weight > 0:
            rundir.log("resume: the checkpoint holds no imitation anchor (written before its state was kept): the run "
                       "goes on without warm_start.keep_weight's imitation", echo=echo)
        return False
    from . import warmstart
    say = lambda line: rundir.log(line, echo=echo)  # noqa: E731
    record = (warmstart.record_in_this_process(cfg, say) if workers == 0
              else warmstart.record_in_processes(cfg, workers, say))
    observation, mask = network_spec(cfg)
    if resume is not None:  # the anchor as the checkpoint left it; the clone itself is in the checkpoint
        figures = warmstart.resume_anchor(cfg, learner.core, cfg.train.algo, mask, observation, record,
                                          learner.restored_anchor, say)
        rundir.event("warm_start_resumed", time_s=round(learner.elapsed, 2), **figures)
        return False
    say(f"warm start: teacher {cfg.warm_start.teacher!r}, {cfg.warm_start.episodes} episode(s), "
        f"{cfg.warm_start.updates} updates (before the first parameters go out; counts in the run's time)")
    figures = warmstart.warm_start(cfg, learner.core, cfg.train.algo, observation, mask, record, say)
    rundir.event("warm_start", time_s=round(learner.elapsed, 2), **figures)
    return True


def _evaluate_the_warm_start(cfg: Config, learner: Learner, warm: bool) -> None:
    """Epoch 0: the warm-started policy itself, before any RL (once the evaluator exists)."""
    if warm and cfg.train.eval_every_episodes:
        learner.request_eval(new_epoch=True)


def run_debug(cfg: Config, rundir: RunDir, resume: Resume | dict[str, Any] | None = None,
              echo: bool = True) -> Learner:
    """Learner, one actor and the evaluator on one loop; deterministic for a seed."""
    torch.set_num_threads(1)  # same numerics as an actor process, and no oversubscription under pytest -n 2
    _seed_everything(cfg.train.seed)
    resume = _as_resume(resume)
    run_id = _run_id(rundir, resume)
    hub = InProcHub(run_id, limits=message_limits(cfg))
    learner = _restored_learner(  # one evaluator, in-process
        lambda state: make_learner(cfg, hub.learner_side(), rundir, run_id, state, echo, evaluators=1), rundir, resume)
    warm = _warm_start(cfg, learner, rundir, resume, 0, echo)  # before the actor's simulation: one per process
    actor = make_actor(cfg, 0, hub.actor_side(0), run_id, learner.actor_episodes.get(0, 0), n_actors=1)
    evaluator = None
    if cfg.train.eval_every_episodes:
        specs = env_specs(actor.runner.env)
        evaluator = Evaluator(cfg, build_policy(cfg, specs.observation.shape, specs.n_actions, specs.n_agents),
                              actor.runner.env, hub.actor_side(EVALUATOR_ID, channel="evaluator"), run_id,
                              env_free=lambda: actor.runner.at_boundary,
                              last_epoch=learner.eval_epoch if resume is not None else -1)  # epoch 0: a warm start
    rundir.log(f"debug run {run_id}: {cfg.train.algo}, one actor, in-process transport", echo=echo)
    if evaluator is not None and cfg.train.evaluators > 1:
        rundir.log(f"train.evaluators = {cfg.train.evaluators} applies to distributed runs; debug mode has one "
                   "in-process evaluator", echo=echo)
    rundir.event("start", run_id=run_id, algo=cfg.train.algo, mode="debug", workers=1, code=code_version())
    learner.publish(force=True)
    _evaluate_the_warm_start(cfg, learner, warm)
    try:
        with _stop_on_signals(learner), learner.finishing():
            while True:
                actor.step()
                running = learner.step(timeout_ms=0)
                if evaluator is not None:
                    evaluator.step()
                    while (m := hub.learner_side().recv(0)) is not None:  # take the eval rows now
                        learner.handle(m)
                if not running:
                    break
    finally:
        actor.runner.env.close()
    learner.debug_actor = actor  # for tests and post-mortems
    return learner


# ----------------------------------------------------------------- distributed: processes
def _config_from_text(text: str) -> Config:
    return from_dict(tomllib.loads(text), source="(from the learner)")


def _keep_freed_memory() -> None:
    """Tell glibc to keep freed memory instead of handing it back to the kernel at once.

    A rollout's batched forward and backward allocate tens of MB of fresh tensors; with glibc's
    defaults each one is a new mmap, so every rollout took 3000-4400 minor page faults, and the
    forward + backward took 32-36 ms instead of 19-21 ms (docs/benchmarks.md, "Where the time
    goes"). The same as MALLOC_MMAP_THRESHOLD_=256 MiB, MALLOC_TRIM_THRESHOLD_=1 GiB; RSS then
    stays near its peak instead of breathing. Not glibc (macOS, musl): nothing to do.
    DIST_TLC_MALLOPT=0 in the environment turns it off (for measuring it)."""
    if os.environ.get("DIST_TLC_MALLOPT", "1") == "0":
        return
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 256 << 20)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 1 << 30)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def _last_error_to(path: str) -> Iterator[None]:
    """An exception that ends this process goes to `path` (when given): its one-line summary first,
    which the supervisor puts in its log line, its event and, if the run cannot go on, its final
    error; then the traceback. stderr gets the one line and where the traceback is."""
    try:
        yield
    except Exception as e:
        if not path:
            raise
        line = f"{type(e).__name__}: {e}".replace("\n", " ")[:2000]
        Path(path).write_text(line + "\n\n" + traceback.format_exc())
        print(f"[{time.strftime('%H:%M:%S')}] {Path(path).stem}: {line} (traceback in {path})", file=sys.stderr,
              flush=True)
        sys.exit(1)


def actor_main(cfg_text: str, actor_id: int, data_address: str, param_address: str, run_id: str | None,
               first_episode: int, n_actors: int, keys_dir: str, parent_pid: int, error_path: str = "",
               params_via_forwarder: bool = False, incarnation: int | None = None) -> None:
    """Entry point of an actor process (spawned locally, or started on another host via --connect).

    params_via_forwarder: param_address is this host's ParamForwarder on loopback (no CURVE there;
    the forwarder holds the host's one encrypted subscription to the learner). incarnation: what
    its messages carry, from the supervisor that started it (None: the actor draws one)."""
    name_process(process_name(actor_id))
    _keep_freed_memory()
    logging.basicConfig(level=logging.WARNING, format="[%(asctime)s] %(message)s", datefmt="%H:%M:%S")
    torch.set_num_threads(1)
    with _last_error_to(error_path):
        cfg = _config_from_text(cfg_text)
        _seed_everything(cfg.train.seed * 1000 + actor_id)
        curve = ClientKeys.load(keys_dir) if keys_dir else None
        transport = ActorEndpoint(run_id, data_address, param_address, curve=curve,
                                  plain_params=params_via_forwarder)
        actor = make_actor(cfg, actor_id, transport, run_id, first_episode, n_actors=n_actors, incarnation=incarnation)
        try:
            actor.run(should_stop=(lambda: not procs.parent_alive(parent_pid)) if parent_pid else (lambda: False))
        except KeyboardInterrupt:  # Ctrl-C reaches the whole process group; the learner checkpoints
            pass
        finally:
            actor.runner.env.close()
            transport.close()


def evaluator_main(cfg_text: str, data_address: str, param_address: str, run_id: str, index: int,
                   keys_dir: str, parent_pid: int, error_path: str = "", incarnation: int | None = None) -> None:
    """Entry point of evaluator `index` (0 .. train.evaluators - 1): its id is evaluator_id(index),
    and it hears only the requests on its own channel (evaluator_channel(index)). incarnation: as
    for actor_main."""
    with _last_error_to(error_path):
        _evaluator_main(cfg_text, data_address, param_address, run_id, index, keys_dir, parent_pid, incarnation)


def _evaluator_main(cfg_text: str, data_address: str, param_address: str, run_id: str, index: int,
                    keys_dir: str, parent_pid: int, incarnation: int | None) -> None:
    name_process(process_name(evaluator_id(index)))
    _keep_freed_memory()
    torch.set_num_threads(1)
    cfg = _config_from_text(cfg_text)
    curve = ClientKeys.load(keys_dir) if keys_dir else None
    transport = ActorEndpoint(run_id, data_address, param_address, curve=curve, channel=evaluator_channel(index))
    from .env import make_network_env
    env = make_network_env(cfg)
    specs = env_specs(env)
    model = build_policy(cfg, specs.observation.shape, specs.n_actions, specs.n_agents)
    try:
        # no floor (last_epoch -1): the learner sends a restarted evaluator only what it assigns it,
        # which may be an epoch older than others already answered (a re-assigned request)
        Evaluator(cfg, model, env, transport, run_id, evaluator_id=evaluator_id(index), incarnation=incarnation).run(
            should_stop=lambda: not procs.parent_alive(parent_pid))
    except KeyboardInterrupt:
        pass
    finally:
        env.close()
        transport.close()


class Supervisor:
    """Starts actor processes, restarts one that died or went silent (same id, same seed stream),
    and decides when the run cannot make progress (`failure`): an actor that exits before its
    first decision in every one of FAILED_STARTS starts in a row (its files or its environment are
    broken: restarting will not help), or no decision from anyone within
    transport.startup_timeout_seconds. A healthy actor's occasional crash is restarted as before."""

    FAILED_STARTS = 3

    def __init__(self, cfg: Config, learner: ForSupervisor, endpoint: LearnerEndpoint, workers: int, keys_dir: str,
                 rundir: RunDir, run_id: str):
        """learner: what the supervisor reads of the learner and tells it (Learner.for_supervisor)."""
        self.cfg, self.learner, self.endpoint, self.workers, self.keys_dir = cfg, learner, endpoint, workers, keys_dir
        self.rundir, self.run_id = rundir, run_id
        self.text = cfg.to_toml()
        self.procs: dict[int, Any] = {}
        self.started_at: dict[int, float] = {}
        self.restarts: dict[int, list[float]] = {}  # actor id -> times of its restarts
        self.failed_starts: dict[int, int] = {}  # actor id -> starts in a row that ended before a decision
        self.failure: str | None = None  # why the run cannot go on
        self.started_wall: dict[int, float] = {}  # wall time of each process's start (its error file is newer)
        self._t0 = self._last_check = time.monotonic()
        self.errors_dir = rundir.path / "errors"

    def error_path(self, actor_id: int) -> Path:
        return self.errors_dir / f"{process_name(actor_id)}.txt"

    def last_error(self, actor_id: int) -> str:
        """The exception the process's last incarnation died of (its one line), or ''."""
        path = self.error_path(actor_id)
        try:
            if path.stat().st_mtime >= self.started_wall.get(actor_id, 0.0):
                return path.read_text().split("\n", 1)[0].strip()
        except OSError:
            pass
        return ""

    def start(self, actor_id: int) -> None:
        self.errors_dir.mkdir(parents=True, exist_ok=True)
        self.error_path(actor_id).unlink(missing_ok=True)
        index = evaluator_index(actor_id)
        # the process's incarnation, secret (handed over the start pipe, not the command line): the
        # learner credits this id's liveness only to messages that carry it (Learner.process_started),
        # so a message forged by someone who reads the parameter broadcast cannot keep a hung process alive
        incarnation = new_incarnation()
        if index is not None:
            # a restarted evaluator gets no floor: the learner re-sends or re-assigns what it held
            args = (self.text, self.endpoint.data_address, self.endpoint.param_address, self.run_id,
                    index, self.keys_dir, os.getpid(), str(self.error_path(actor_id)))
            proc = procs.process(evaluator_main, args, {"incarnation": incarnation}, daemon=True,
                                 name="dist_tlc-evaluator" + (f"-{index}" if index else ""))
        else:
            args = (self.text, actor_id, self.endpoint.data_address, self.endpoint.param_address,
                    self.run_id, self.learner.first_episode(actor_id), self.workers,
                    self.keys_dir, os.getpid(), str(self.error_path(actor_id)))
            proc = procs.process(actor_main, args, {"incarnation": incarnation},
                                 name=f"dist_tlc-actor-{actor_id}", daemon=True)
        self.learner.started(actor_id, incarnation)
        self.started_wall[actor_id] = time.time() - 1.0
        proc.start()
        self.procs[actor_id] = proc
        self.started_at[actor_id] = time.monotonic()

    def start_all(self) -> None:
        for i in range(self.workers):
            self.start(i)
        if self.cfg.train.eval_every_episodes:
            for eid in self.learner.evaluator_ids:  # train.evaluators of them: evaluator_id(0), (1), ...
                self.start(eid)

    def check(self) -> None:
        now = time.monotonic()
        if now - self._last_check < 1.0:
            return
        self._last_check = now
        t = self.cfg.transport
        timeout = t.actor_timeout_seconds
        for actor_id, proc in list(self.procs.items()):
            silent = now - self.learner.last_heard(actor_id, since=self.started_at[actor_id]) > timeout
            if proc.is_alive() and not silent:
                continue
            exit_code = None if proc.is_alive() else proc.exitcode
            why = f"exited with code {exit_code}" if not proc.is_alive() else f"silent for {timeout:.0f} s"
            if proc.is_alive():
                proc.kill()
                proc.join(5)
            error = self.last_error(actor_id)
            index = evaluator_index(actor_id)
            many = len(self.learner.evaluator_ids) > 1
            name = f"actor {actor_id}" if index is None else f"evaluator {index}" if many else "evaluator"
            rd = self.rundir
            fields = dict(process=process_name(actor_id), actor_id=actor_id, why=why, exit_code=exit_code,
                          last_error=error, time_s=self.learner.time_s())
            if index is None:
                worked = self.learner.worked_since(actor_id, self.started_at[actor_id])
                self.failed_starts[actor_id] = 0 if worked else self.failed_starts.get(actor_id, 0) + 1
                n = self.failed_starts[actor_id]
                if n >= min(self.FAILED_STARTS, t.max_restarts + 1):
                    self.failure = (f"actor {actor_id} {why} before its first decision in each of its last {n} starts; "
                                    f"the run cannot make progress. Last error: {error or 'none reported'}")
                    rd.event("gave_up", **fields, restarts_in_window=len(self.restarts.get(actor_id, [])))
                    del self.procs[actor_id]
                    return
            recent = [r for r in self.restarts.get(actor_id, []) if now - r < t.restart_window_seconds]
            said = f"{name} {why}" + (f" ({error})" if error else "")
            if len(recent) >= t.max_restarts:
                rd.log(f"{said}; restarted {len(recent)} times in the last "
                       f"{t.restart_window_seconds:.0f} s, leaving it down; training goes on without it")
                rd.event("gave_up", **fields, restarts_in_window=len(recent))
                del self.procs[actor_id]
                if index is not None:  # what it was evaluating goes to another evaluator, and nothing more to it
                    self.learner.evaluator_lost(actor_id, down=True)
                continue
            self.restarts[actor_id] = recent + [now]
            rd.log(f"{said}; restarting it under the same id ({len(recent) + 1} restarts "
                   f"in the last {t.restart_window_seconds:.0f} s)")
            rd.event("restart", **fields, restarts_in_window=len(recent) + 1)
            if index is not None:  # before the new process is heard from: its first word is a fresh start
                self.learner.evaluator_lost(actor_id)
            self.start(actor_id)
        if not self.learner.decided() and now - self._t0 > t.startup_timeout_seconds:
            errors = [f"actor {i}: {e}" for i in range(self.workers) if (e := self.last_error(i))]
            self.failure = (f"no decision from any actor in the first {t.startup_timeout_seconds:.0f} s "
                            f"(transport.startup_timeout_seconds); the run cannot make progress"
                            + (f". Last errors: {'; '.join(errors)}" if errors else ""))
        elif all(map(is_evaluator, self.procs)) and not self.learner.decided():
            self.failure = "every actor is down and none made a decision; the run cannot make progress"

    def heard_from(self, actor_id: int) -> bool:
        """Has the learner heard from the process running `actor_id` now (its incarnation) since it started?"""
        since = self.started_at[actor_id]
        return self.learner.last_heard(actor_id, since=since) > since

    def stop(self, grace_s: float = 10.0, tell: Callable[[], None] | None = None) -> None:
        """After the learner's final checkpoint and stop broadcast: every process ends. One the learner
        never heard from since its start is still starting (importing torch, loading its simulation):
        it holds no work, and one that subscribes after the broadcast never sees it and would sit out
        the whole grace waiting for parameters (a 3 s training took 19 s); it is terminated at once.
        The others get `grace_s` to see the broadcast and exit on their own (closing their
        simulation), then are terminated. `tell` (the stop broadcast again) is called every
        STOP_REPEAT_SECONDS meanwhile: a busy process's full socket queue drops a broadcast (the
        PUB's high-water mark), and one that lost all three of finish() used to sit out the grace."""
        for actor_id, proc in self.procs.items():
            if proc.is_alive() and not self.heard_from(actor_id):
                proc.terminate()
        deadline = time.monotonic() + grace_s
        for proc in self.procs.values():
            while proc.is_alive() and (left := deadline - time.monotonic()) > 0:
                if tell is not None:
                    tell()
                proc.join(left if tell is None else min(STOP_REPEAT_SECONDS, left))
        for proc in self.procs.values():
            if proc.is_alive():
                proc.terminate()
                proc.join(2)


STOP_REPEAT_SECONDS = 0.25  # the stop broadcast is repeated this often while the run's processes exit
REMOTE_STOP_SECONDS = 5.0  # and for at most this long after, while remote (--connect) hosts are connected


def _see_remote_actors_off(endpoint: LearnerEndpoint, publish_stop: Callable[[], None],
                           seconds: float = REMOTE_STOP_SECONDS) -> None:
    """Once the local processes are gone, the peers still on the parameter broadcast are other hosts'
    (`--connect` actors, or their forwarder). No supervisor stops them: they exit on the stop
    broadcast, and one that lost it (a full queue while it was busy: the PUB drops what a subscriber
    cannot take, and closing the PUB discards what is still queued) waited
    transport.learner_timeout_seconds (120 s) for parameters before exiting. So the stop goes out
    again every STOP_REPEAT_SECONDS until no peer is left (a host whose actors have exited closes
    its connection) or `seconds` pass. A run without remote peers loses no time here."""
    deadline = time.monotonic() + seconds
    while endpoint.param_peers() > 0 and time.monotonic() < deadline:
        publish_stop()
        time.sleep(STOP_REPEAT_SECONDS)


def run_distributed(cfg: Config, workers: int, rundir: RunDir, resume: Resume | dict[str, Any] | None = None,
                    echo: bool = True) -> Learner:
    torch.set_num_threads(1)  # 2-core machines: actors need the cores more than the learner's BLAS
    name_process(LEARNER_PROCESS)
    _keep_freed_memory()
    _seed_everything(cfg.train.seed)
    t = cfg.transport
    resume = _as_resume(resume)
    run_id = _run_id(rundir, resume)
    curve = ServerKeys.load(t.keys_dir) if t.keys_dir else None
    param_port = t.param_port or (t.data_port + 1 if t.data_port else 0)
    endpoint = LearnerEndpoint(run_id, t.host, t.data_port, param_port, curve=curve, allow_insecure=t.insecure,
                               limits=message_limits(cfg))
    try:
        learner = _restored_learner(lambda state: make_learner(cfg, endpoint, rundir, run_id, state, echo),
                                    rundir, resume)
    except BaseException:
        endpoint.close()  # no learner to run: free the ports and the auth thread
        raise
    try:
        warm = _warm_start(cfg, learner, rundir, resume, workers, echo)
    except BaseException:
        endpoint.close()
        raise
    sup = Supervisor(cfg, learner.for_supervisor(), endpoint, workers, t.keys_dir, rundir, run_id)
    rundir.log(f"run {run_id}: {cfg.train.algo}, {workers} actor processes; learner at {endpoint.data_address} "
               f"(params {endpoint.param_address}); remote actors join with "
               f"--connect {endpoint.data_address}", echo=echo)
    rundir.event("start", run_id=run_id, algo=cfg.train.algo, mode="distributed", workers=workers,
                 code=code_version(), address=endpoint.data_address)
    learner.publish(force=True)
    sup.start_all()
    _evaluate_the_warm_start(cfg, learner, warm)
    learner.supervisor = sup  # for post-mortems
    peers = 0
    try:
        with _stop_on_signals(learner):  # also while the children exit: a second signal stops at once
            with learner.finishing():
                while learner.step(timeout_ms=20):
                    if learner.stop_requested:  # a signal during the step: no restarts now, the run is ending
                        break
                    sup.check()
                    now_peers = endpoint.param_peers()
                    if now_peers != peers:  # what one broadcast costs: a send per peer
                        peers = now_peers
                        rundir.event("param_peers", n=peers, time_s=round(learner.elapsed, 2))
                    if sup.failure:
                        learner.fail(sup.failure)
                        break
                if learner.budget_reached() and not (learner.stop_requested or sup.failure):
                    learner.await_evaluations(cfg.train.final_eval_wait_seconds)
            sup.stop(tell=lambda: learner.publish(stop=True))
            _see_remote_actors_off(endpoint, lambda: learner.publish(stop=True))
    finally:
        # every child, not only sup.procs: a Ctrl-C can land while the supervisor is starting a
        # replacement, before it is recorded; a survivor would keep the launcher's stdout open
        for proc in mp.active_children():  # includes every process in sup.procs that is still alive
            proc.kill()
        for proc in mp.active_children():
            proc.join(2)
        endpoint.close()
    return learner


def run_remote_actors(cfg: Config, connect: str, workers: int, first_id: int = 0, param_port: int = 0,
                      total_actors: int = 0) -> None:
    """Actors on this host for a learner elsewhere: `--connect tcp://HOST:PORT` (params on PORT+1).

    total_actors: the run's actors on every host, so that Ape-X's epsilon ladder is the same one
    on every host (0: first_id + workers, right for the host with the highest ids)."""
    host, _, port = connect.rpartition(":")
    if not host.startswith("tcp://") or not port.isdigit():
        raise ValueError(f"--connect {connect!r}: expected tcp://HOST:PORT of the learner's data port")
    if first_id < 0 or workers < 1:
        raise ValueError(f"--actor-id-offset {first_id} / --workers {workers}: need an offset >= 0 and >= 1 worker")
    if total_actors and total_actors < first_id + workers:
        raise ValueError(f"--total-actors {total_actors} is less than --actor-id-offset {first_id} + --workers "
                         f"{workers}: the run's actor ids must fit in it")
    n_actors = total_actors or max(cfg.train.workers, first_id + workers)
    param_address = f"{host}:{param_port or cfg.transport.param_port or int(port) + 1}"
    forwarder = None
    if cfg.transport.forwarder:  # this host's one subscription; the actors subscribe to it on loopback
        keys = ClientKeys.load(cfg.transport.keys_dir) if cfg.transport.keys_dir else None
        forwarder = ParamForwarder(param_address, curve=keys)
        print(f"[{time.strftime('%H:%M:%S')}] {workers} actors here share one parameter stream from "
              f"{param_address} (forwarder on {forwarder.address})", file=sys.stderr, flush=True)
    text = cfg.to_toml()
    actors = [procs.process(actor_main, (text, first_id + i, connect, forwarder.address if forwarder else param_address,
                                         None, 0, n_actors, cfg.transport.keys_dir, 0, "", forwarder is not None),
                            name=f"dist_tlc-actor-{first_id + i}")
              for i in range(workers)]
    try:
        for p in actors:
            p.start()
        for p in actors:
            p.join()
    finally:
        for p in actors:  # Ctrl-C reaches the actors too: give them a moment to send their last messages
            p.join(5)
            if p.is_alive():
                p.kill()
        if forwarder is not None:
            forwarder.close()


def open_run(cfg: Config, run_dir: str | Path | None, resume: str | Path | None) -> tuple[Config, RunDir, Resume | None]:
    """The run directory and, with --resume, the config and checkpoints saved in it.

    A fresh run claims its folder (RunDir.claim): one that holds another run is refused, so
    nothing of that run is overwritten or pruned. On resume, `cfg` is what the command line asks
    for (the run's config.toml, or --config, with the flags and --set applied): keys of
    config.RESUMABLE (budgets, workers, intervals, device, transport) are taken from it, and any
    other difference is refused with one ConfigError. The newest checkpoint that reads must belong
    to the folder's run: its run id is the one run.json records and its config is config.toml's
    but for RESUMABLE keys; else RunDirError, before anything in the folder changes."""
    from .rundir import new_run_dir
    if resume:
        rd = RunDir(resume, create=False)
        if not (rd.path / "config.toml").is_file():
            raise FileNotFoundError(f"--resume {resume}: no config.toml there; not a run directory")
        saved_text = (rd.path / "config.toml").read_text()
        cfg_run = merge_for_resume(rd.read_config(), cfg)
        folder = {"run_id": rd.run_id()}  # None for a folder from before run.json: the newest checkpoint's

        def belongs(state: dict[str, Any], path: Path) -> None:
            folder["run_id"] = folder["run_id"] or state.get("run_id")
            rd.check_checkpoint_belongs(state, path, folder["run_id"], saved_text)

        rd.remove_stale_temporaries()
        checkpoints = rd.readable_checkpoints(belongs)
        first = next(checkpoints, None)
        if first is None:
            raise FileNotFoundError(f"--resume {resume}: no readable checkpoint in {rd.path / 'checkpoints'}")
        rd.record_run_id(folder["run_id"])
        rd.write_config(cfg_run)  # what this segment runs with, so a later resume starts from it
        return cfg_run, rd, Resume(first[0], first[1], checkpoints)
    rd = RunDir.claim(run_dir or new_run_dir(cfg), uuid.uuid4().hex[:12])
    rd.write_config(cfg)
    return cfg, rd, None
