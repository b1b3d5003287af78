"""The learner: applies what actors send, publishes parameters, keeps the run's books.

`Learner` is the shell (messages, duplicates and gaps, counters, budgets, evaluation schedule,
metrics, checkpoints, learner incarnations); the algorithm is a `LearnerCore` (algos/core.py)
built from the `ALGOS` entry, whose `message_kind` and `on_policy` tell the shell what to pass it
and what to drop across a learner restart.
"""
from __future__ import annotations

import bisect
import contextlib
import json
import math
import random
import time
import uuid
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np
import torch

from .algos.core import Algo, LearnerCore
from .books import SUMMARY, Books, Clock, Drops, Progress, mean_of
from .config import Config, ConfigError
from .events import evaluator_id, evaluator_index
from .models import state_to_arrays
from .rundir import CheckpointError, RestoreError, RunDir, one_line
from .transport import Message
from .transport.messages import LearnerTransport, evaluator_channel

HIGHER_IS_BETTER = ("mean_reward",)


@dataclass
class _Assignment:
    epoch: int
    sent_at: float  # when the request last went out (it is repeated every repeat_seconds until answered)
    incarnation: int | None  # of the evaluator process it went to; None until that evaluator is heard from


class EvalPool:
    """Which evaluator evaluates which epoch: the learner's books of its evaluation requests.

    Pure bookkeeping (no transport, no clock of its own: callers pass `now`), so it is tested
    without processes. Every evaluator has its own broadcast channel; a request goes to one free
    evaluator only, so no two evaluate the same epoch. An evaluator is busy from the moment it is
    sent a request until its answer for that epoch arrives, and the request is repeated to it every
    `repeat_seconds` meanwhile (PUB/SUB may drop a message; a restarted evaluator has missed it).

    When every evaluator is busy, the newest unassigned epoch waits (`fresh`); a newer epoch
    replaces it, and the replaced one is skipped: newest wins, as with the one evaluator of old.
    When an evaluator is lost (its process died, was restarted, or answers under a new process
    incarnation), its unanswered epoch goes back to `requeued`, and the next free evaluator gets
    it before any fresh epoch: a lost request is re-assigned, never skipped. Answers may arrive in
    any order; `result` hands back the request of the first answer for an epoch (the parameters
    that were evaluated, for best.pt) and None for any later one.
    """

    def __init__(self, evaluator_ids: Sequence[int], repeat_seconds: float):
        if not evaluator_ids or any(evaluator_index(e) is None for e in evaluator_ids):
            raise ValueError(f"evaluator ids must be <= -1 (events.evaluator_id), got {list(evaluator_ids)}")
        self.ids = list(evaluator_ids)
        self.repeat_seconds = repeat_seconds
        self.requests: dict[int, Message] = {}  # epoch -> its request, while in flight (for best.pt)
        self.assigned: dict[int, _Assignment] = {}  # evaluator id -> what it is evaluating
        self.fresh: int | None = None  # the newest epoch no evaluator has been given yet
        self.requeued: list[int] = []  # epochs whose evaluator was lost, oldest first
        self.incarnation: dict[int, int] = {}  # evaluator id -> the process incarnation its messages carry
        self.retired: dict[int, set[int]] = {}  # evaluator id -> incarnations of its processes that are gone
        self.down: set[int] = set()  # evaluators left down: nothing is assigned to them any more
        self.evaluated: Counter[int] = Counter()  # evaluator id -> epochs it answered first
        self._turns = 0  # assignments so far; self._last_turn[eid]: when eid last got one
        self._last_turn: dict[int, int] = {}

    def submit(self, epoch: int, request: Message) -> int | None:
        """A new epoch to evaluate; returns the epoch it supersedes (skipped: never assigned), if any."""
        if epoch in self.requests:
            raise ValueError(f"epoch {epoch} was submitted twice")
        skipped, self.fresh = self.fresh, epoch
        if skipped is not None:
            del self.requests[skipped]
        self.requests[epoch] = request
        return skipped

    def free(self) -> list[int]:
        """Evaluators with nothing to do, in the order they get work: those already heard from
        first (a process still starting may not listen yet), then the one idle longest, so the work
        spreads over all of them (and a broken one shows up early), then by index."""
        idle = [e for e in self.ids if e not in self.assigned and e not in self.down]
        return sorted(idle, key=lambda e: (e not in self.incarnation, self._last_turn.get(e, -1), evaluator_index(e)))

    def due(self, now: float) -> list[tuple[int, Message]]:
        """(evaluator id, request) to send now: waiting epochs handed to free evaluators (re-queued
        ones first), and requests unanswered for repeat_seconds sent again to the same evaluator."""
        out = []
        for eid, a in self.assigned.items():
            if now - a.sent_at >= self.repeat_seconds:
                a.sent_at = now
                out.append((eid, self.requests[a.epoch]))
        for eid in self.free():
            if self.requeued:
                epoch = self.requeued.pop(0)
            elif self.fresh is not None:
                epoch, self.fresh = self.fresh, None
            else:
                break
            self.assigned[eid] = _Assignment(epoch, now, self.incarnation.get(eid))
            self._turns += 1
            self._last_turn[eid] = self._turns
            out.append((eid, self.requests[epoch]))
        return out

    def seen(self, eid: int, incarnation: int) -> int | None:
        """A message from evaluator `eid` under process `incarnation`. If it comes from a new
        process while the old one held a request, that request is lost: returns its epoch
        (re-queued). Messages of a retired incarnation (a process already known to be gone) change nothing."""
        if eid not in self.ids or incarnation in self.retired.get(eid, ()):
            return None
        previous = self.incarnation.get(eid)
        self.incarnation[eid] = incarnation
        a = self.assigned.get(eid)
        if a is None:
            return None
        if a.incarnation is None:  # assigned before we knew it: it went to this process...
            a.incarnation = incarnation
            # ...which may not have been listening yet (a process speaks once its socket is up and
            # its simulation built): send it again now rather than repeat_seconds later
            a.sent_at = -math.inf
            return None
        if a.incarnation != incarnation:
            self.retired.setdefault(eid, set()).add(a.incarnation)
            if previous is not None:
                self.retired[eid].add(previous)
            return self._requeue(eid)
        return None

    def lost(self, eid: int, down: bool = False) -> int | None:
        """Evaluator `eid`'s process is gone (the supervisor restarts it, or leaves it `down`):
        returns the epoch it held, re-queued for the next free evaluator."""
        if eid not in self.ids:
            return None
        if eid in self.incarnation:
            self.retired.setdefault(eid, set()).add(self.incarnation.pop(eid))
        if down:
            self.down.add(eid)
        return self._requeue(eid) if eid in self.assigned else None

    def _requeue(self, eid: int) -> int | None:
        epoch = self.assigned.pop(eid).epoch
        if epoch in self.requests:  # not answered meanwhile by another evaluator
            bisect.insort(self.requeued, epoch)
            return epoch
        return None

    def result(self, eid: int, epoch: int) -> Message | None:
        """Evaluator `eid` answered `epoch`: it is free again (if that was its request). Returns the
        request (the parameters it evaluated) for the first answer, None for a repeat or an epoch
        never requested (its rows must not be recorded twice), or from something not an evaluator."""
        if eid not in self.ids:
            return None
        a = self.assigned.get(eid)
        if a is not None and a.epoch == epoch:
            del self.assigned[eid]
        request = self.requests.pop(epoch, None)
        if request is None:
            return None
        self.evaluated[eid] += 1
        if epoch in self.requeued:
            self.requeued.remove(epoch)
        if self.fresh == epoch:
            self.fresh = None
        for other, held in list(self.assigned.items()):  # re-assigned after a loss, answered by the first after all
            if held.epoch == epoch:
                del self.assigned[other]
        return request

    def channel(self, eid: int) -> str:
        return evaluator_channel(evaluator_index(eid))  # type: ignore[arg-type]  # ids are checked in __init__


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("train.device = 'cuda' but torch sees no CUDA device; use 'auto' or 'cpu'")
    return torch.device(name)


class Learner:
    """Shell: receive, apply, publish, evaluate-on-schedule, log, checkpoint, stop at the budget."""

    PUBLISH_EVERY_SECONDS = 1.0  # also re-publish on a timer so late or restarted actors get parameters
    EVAL_REPEAT_SECONDS = 3.0  # re-send an unanswered evaluation request (PUB/SUB may drop; a restarted evaluator)

    def __init__(self, cfg: Config, algo: Algo, core: LearnerCore, transport: LearnerTransport, rundir: RunDir,
                 run_id: str, resume: dict[str, Any] | None = None, echo: bool = True, evaluators: int | None = None):
        """evaluators: how many evaluators answer this learner (ids -1, -2, ...; channels "evaluator",
        "evaluator/1", ...); None: train.evaluators. The debug loop has one whatever the config says."""
        self.cfg, self.algo, self.core, self.transport, self.rundir, self.run_id = cfg, algo, core, transport, rundir, run_id
        self.echo = echo
        self.hash = cfg.fingerprint()
        self.steps = 0
        self.episodes = 0
        self.eval_epoch = 0
        self.actor_episodes: dict[int, int] = {}
        self.eval_history: list[dict] = []
        elapsed_before = 0.0  # wall-clock seconds of earlier segments of a resumed run
        self.contributions: Counter[int] = Counter()  # actor id -> messages applied, over the whole run
        # A fresh token per learner process, sent with the parameters and echoed by actors in their
        # messages: after a restart (--resume) the update counter goes back to the checkpoint, so a
        # gradient an actor computed against the dead learner's parameters can carry a version the
        # new learner also reaches. The token tells them apart; such gradients are dropped.
        self.incarnation = uuid.uuid4().hex[:12]
        if resume is not None:
            try:
                elapsed_before = self._restore(resume)
            except Exception as e:  # noqa: BLE001 - whatever does not fit: --resume tries the previous checkpoint
                raise RestoreError(one_line(e)) from e
        if cfg.train.writes_tensorboard:
            from .tensorboard import TensorBoardSink
            rundir.sinks.append(TensorBoardSink(rundir.path))
        self.clock = Clock(cfg.train, elapsed_before, self.steps)
        self.last_seen: dict[int, float] = {}
        self.last_work: dict[int, float] = {}  # actor id -> when its last gradients/transitions arrived
        self.failure: str | None = None  # set by fail(): the run ended because it could not make progress
        self._last_seq: dict[int, tuple[int, int]] = {}
        # ids the supervisor runs -> the incarnations of the processes it started under them, newest
        # last (process_started): liveness is credited to the newest only, and an incarnation it never
        # started is refused. Ids it does not run (remote actors, the debug loop) are not bound.
        self.processes: dict[int, list[int]] = {}
        self.max_message_steps = algo.decisions_per_message(cfg)  # what one message can spend of the budget
        self.seq_gaps = int(resume["counters"].get("seq_gaps", 0)) if resume else 0  # see handle()
        self._published_version = -1
        self._published_at = 0.0
        # evaluation requests: parameters as they were when each epoch ended, and who evaluates which
        n_evaluators = cfg.train.evaluators if evaluators is None else evaluators
        self.evals = EvalPool([evaluator_id(i) for i in range(n_evaluators)], self.EVAL_REPEAT_SECONDS)
        self.eval_skipped: Counter[str] = Counter()  # why -> epochs not evaluated (eval_skipped events)
        self.best = self.rundir.read_best()  # {"epoch", "metric", "value", ...} of checkpoints/best.pt
        # the run's books (CSV rows, log lines, events, the progress line) and what was dropped
        self.books = Books(rundir, echo, cfg.train.log_every_seconds, core.metric_names, self.steps, core.updates)
        self.drops = Drops(self.books)
        self.dropped = self.drops.counts
        self._last_ckpt_updates = self.core.updates
        self.stop_requested = False
        self.stopped_by: str | None = None  # the signal that asked for the stop (request_stop), if one did
        every = cfg.train.eval_every_epochs
        if cfg.train.eval_every_episodes and every > 1:
            self.books.log(f"evaluating epochs {every}, {2 * every}, ... (train.eval_every_epochs = {every}); "
                           "the others are not requested (events.jsonl: eval_skipped, not_requested)")

    # ------------------------------------------------------------- parameters
    def publish(self, force: bool = False, stop: bool = False) -> None:
        now = time.monotonic()
        due = self.core.updates - self._published_version >= self.cfg.train.publish_every
        if not (force or stop or due or now - self._published_at >= self.PUBLISH_EVERY_SECONDS):
            return
        msg = self._params_message(stop)
        self.transport.publish(self._on_the_wire(msg), channel="actors")
        if stop:  # each evaluator listens on its own channel
            for eid in self.evals.ids:
                self.transport.publish(msg, channel=self.evals.channel(eid))
        self._published_version, self._published_at = self.core.updates, now

    def _on_the_wire(self, msg: Message) -> Message:
        """The actors' copy of a broadcast in transport.param_dtype. float16 halves the bytes; an
        array with a value beyond float16's range (65504) goes as float32 rather than as inf."""
        if self.cfg.transport.param_dtype == "float32":
            return msg
        arrays = {}
        for name, a in msg.arrays.items():
            with np.errstate(over="ignore"):  # an out-of-range value becomes inf: checked next
                half = a.astype(np.float16) if a.dtype == np.float32 else a
            arrays[name] = half if half is a or np.isfinite(half).all() else a
        return Message(msg.kind, msg.run_id, msg.actor_id, msg.param_version, meta=msg.meta, arrays=arrays)

    def _params_message(self, stop: bool) -> Message:
        """The current parameters (a fresh copy) with the run's counters, as actors and the evaluator read them."""
        meta = {"steps": self.steps, "episodes": self.episodes, "eval_epoch": self.eval_epoch,
                "elapsed_s": round(self.elapsed, 2), "stop": stop, "config_hash": self.hash,
                "learner": self.incarnation}
        return Message("params", self.run_id, 0, self.core.updates, meta=meta, arrays=state_to_arrays(self.core.model))

    def request_eval(self, new_epoch: bool = False, now: float | None = None) -> None:
        """At the end of an epoch (new_epoch) that train.eval_every_epochs asks for, take a snapshot
        of the parameters as they are now; then send what EvalPool says is due: a waiting request
        to a free evaluator, on that evaluator's channel, and a request unanswered for
        EVAL_REPEAT_SECONDS again to the evaluator it went to. Epochs not asked for, and epochs
        superseded while every evaluator was busy, are recorded (eval_skipped) with why."""
        now = time.monotonic() if now is None else now
        if new_epoch:
            if self.eval_epoch % self.cfg.train.eval_every_epochs:
                self._eval_not_done(self.eval_epoch, "not_requested")
            else:
                superseded = self.evals.submit(self.eval_epoch, self._params_message(stop=False))
                if superseded is not None:
                    down = len(self.evals.down) == len(self.evals.ids)
                    self._eval_not_done(superseded, "evaluators_down" if down else "evaluators_busy",
                                        superseded_by=self.eval_epoch)
        for eid, request in self.evals.due(now):
            self.transport.publish(request, channel=self.evals.channel(eid))

    def _eval_not_done(self, epoch: int, why: str, **fields: Any) -> None:
        self.eval_skipped[why] += 1
        self.books.event("eval_skipped", epoch=epoch, why=why, **fields, time_s=round(self.elapsed, 2))
        if why != "not_requested":  # by design, every epoch but each k-th: the event is enough
            n = len(self.evals.ids)
            self.books.log(f"epoch {epoch} is not evaluated: {'the' if n > 1 else 'the one'} evaluator"
                           f"{'s were' if n > 1 else ' was'} {why.removeprefix('evaluators_')} when epoch "
                           f"{fields.get('superseded_by')} ended (train.evaluators = {n})", echo=False)

    def evaluator_lost(self, eid: int, down: bool = False) -> None:
        """The supervisor's word that evaluator `eid`'s process is gone (restarted, or left `down`):
        the epoch it was evaluating goes to the next free evaluator."""
        epoch = self.evals.lost(eid, down)
        if epoch is not None:
            self.books.log(f"epoch {epoch}, which evaluator {evaluator_index(eid)} had, goes to the next free "
                           "evaluator", echo=False)

    # ------------------------------------------------------------- messages
    def process_started(self, actor_id: int, incarnation: int) -> None:
        """The supervisor started a process under `actor_id` whose messages carry `incarnation`
        (a secret random number it handed the process): only that process keeps the id alive."""
        self.processes.setdefault(actor_id, []).append(incarnation)

    def handle(self, msg: Message) -> None:
        """One decoded message: decode() checked every field's type and range (messages.SCHEMAS),
        so the meta is read as it is. Counters, budgets and liveness move only for a message that
        is accepted: from a process the supervisor started (for an id it runs), in sequence, and
        taken by its kind's handler (the learner token and the core's checks, for work)."""
        incarnation, number = msg.meta.get("incarnation", 0), msg.meta.get("seq", 0)
        started = self.processes.get(msg.actor_id)
        if started is not None and incarnation not in started:  # forged, or from no process of ours
            self._drop("unknown_process", msg)
            return
        prev = self._last_seq.get(msg.actor_id)
        if prev is not None and incarnation == prev[0]:
            if number <= prev[1]:
                self._drop("duplicate", msg)
                return
            # one actor process, one ordered TCP stream: a skipped number is a message lost in
            # transit (or dropped undecodable by the transport), which should never happen
            self.seq_gaps += number - prev[1] - 1
        self._last_seq[msg.actor_id] = (incarnation, number)
        if evaluator_index(msg.actor_id) is not None:
            lost = self.evals.seen(msg.actor_id, incarnation)
            if lost is not None:
                self.books.log(f"evaluator {evaluator_index(msg.actor_id)} is a new process: epoch {lost}, which the "
                               "old one had, goes to the next free evaluator", echo=False)
        if self._accept(msg) and (started is None or incarnation == started[-1]):
            # the supervisor's liveness: what the process it runs now sent, and what was taken
            self.last_seen[msg.actor_id] = time.monotonic()
            if msg.kind == self.algo.message_kind:
                self.last_work[msg.actor_id] = self.last_seen[msg.actor_id]

    def _accept(self, msg: Message) -> bool:
        """Hand `msg` to its kind's handler; True if it was taken, False if dropped."""
        if msg.kind == self.algo.message_kind:
            return self._on_work(msg)
        if msg.kind == "episode":
            self._on_episode(msg)
            return True
        if msg.kind == "eval":
            return self._on_eval(msg)
        if msg.kind == "heartbeat":
            return True
        self._drop("unexpected_kind", msg)
        return False

    def _on_work(self, msg: Message) -> bool:
        """Gradients or transitions. Their decisions count toward the step budget only once the core
        has taken them, so neither a dropped message nor a forged count moves the budget."""
        steps = msg.meta.get("steps", 0)
        if steps > self.max_message_steps:  # more decisions than one message of this algorithm holds
            self._drop("steps_out_of_range", msg)
            return False
        # on-policy work (a gradient) is only meaningful against the parameters of the learner
        # that published them; off-policy data (transitions) stays valid across a restart
        if self.algo.on_policy and msg.meta.get("learner") != self.incarnation:
            self._drop("other_learner", msg)
            return False
        reason = self.core.on_message(msg)
        if reason is not None:
            self._drop(reason, msg)
            return False
        self.steps += steps
        self.contributions[msg.actor_id] += 1
        return True

    def _drop(self, reason: str, msg: Message) -> None:
        self.drops.add(reason, 1, f"{msg.kind} from actor {msg.actor_id}")

    def _count_transport_drops(self) -> None:
        """What the transport refused (undecodable, over a cap, another run's: messages.decode) joins
        the learner's own drops by reason, so metrics.csv's train/dropped and the done event hold both."""
        self.drops.add_transport(getattr(self.transport, "dropped", {}))

    def _on_episode(self, msg: Message) -> None:
        self.episodes += 1
        ep = msg.meta
        self.actor_episodes[msg.actor_id] = max(self.actor_episodes.get(msg.actor_id, 0),
                                                ep.get("episode_index", 0) + 1)
        self.books.episode({"episodes": self.episodes, "steps": self.steps, "updates": self.core.updates,
                            "actor_id": msg.actor_id, "param_version": msg.param_version}, ep)
        every = self.cfg.train.eval_every_episodes
        if every and self.episodes // every > self.eval_epoch:
            self.eval_epoch = self.episodes // every
            self.request_eval(new_epoch=True)

    def _on_eval(self, msg: Message) -> bool:
        """An evaluator's rows for one epoch. Results may come in any order (several evaluators, a
        re-assigned request): the history stays sorted by epoch, best.pt is decided by value, then by
        the earlier epoch, and a second answer for one epoch is dropped, never recorded twice."""
        epoch = msg.meta.get("epoch", 0)
        sent = self.evals.result(msg.actor_id, epoch)
        if sent is None:
            self._drop("eval_not_in_flight", msg)
            return False
        rows = msg.meta.get("rows", [])
        index = evaluator_index(msg.actor_id)
        extra: dict[str, Any] = {}  # columns that exist only when they say something (k = 1, N = 1: as before)
        if len(self.evals.ids) > 1:
            extra["evaluator"] = index
        if self.cfg.train.eval_every_epochs > 1:
            extra["eval_every_epochs"] = self.cfg.train.eval_every_epochs
        time_s = self.books.eval_rows(rows, msg.meta.get("seconds", 0.0), extra, self.elapsed)
        if rows:
            summary = {"epoch": msg.meta.get("epoch"), "param_version": msg.param_version,
                       **{k: mean_of(rows, k) for k in SUMMARY}}
            bisect.insort(self.eval_history, summary, key=lambda h: int(h.get("epoch") or 0))
            self.books.event("eval", **summary, episodes=len(rows), evaluator=index, time_s=time_s)
            new_best = self._keep_if_best(summary, len(rows), sent)
            delay = f", delay {summary['mean_delay']:.2f} s" if summary["mean_delay"] != "" else ""
            by = f", evaluator {index}" if len(self.evals.ids) > 1 else ""
            # at most one evaluation line per log interval on the terminal (log.txt has every one;
            # the progress line carries the last and the best)
            self.books.log_throttled(
                f"eval epoch {summary['epoch']} (params v{msg.param_version}{by}): waiting "
                f"{summary['mean_waiting_time']:.2f} s, queue {summary['mean_queue']:.2f}{delay}, "
                f"reward {summary['mean_reward']:.3f}{' (best so far: checkpoints/best.pt)' if new_best else ''}")
        return True

    def _keep_if_best(self, summary: dict[str, Any], n_episodes: int, sent: Message) -> bool:
        """Save the evaluated parameters (`sent`: the request the evaluator ran) as
        checkpoints/best.pt when their train.best_metric beats every other evaluated epoch's, the
        earlier epoch winning a tie: the same choice whatever order the results arrive in. These are
        the parameters the evaluator ran, not the learner's newer ones, so best.pt is the policy that
        scored. It was chosen on the evaluation seeds: judge it on others (evaluate's default seeds
        start past them)."""
        metric = self.cfg.train.best_metric
        value = summary.get(metric, "")
        epoch = int(summary.get("epoch") or 0)
        if value == "":
            return False
        if self.best.get("metric") == metric:
            best, best_epoch = self.best["value"], int(self.best.get("epoch") or 0)
            better = (value > best) if metric in HIGHER_IS_BETTER else (value < best)
            if not (better or (value == best and epoch < best_epoch)):
                return False
        model = {k: torch.from_numpy(np.array(v, copy=True)) for k, v in sent.arrays.items()}
        self.best = {"epoch": epoch, "metric": metric, "value": float(value),
                     "episodes": n_episodes, "param_version": sent.param_version,
                     "steps": int(sent.meta.get("steps", 0)), "time_s": float(sent.meta.get("elapsed_s", 0.0))}
        self.rundir.save_best({"model": model, "config": self.cfg.to_toml(), "run_id": self.run_id, "best": self.best,
                               "counters": {"steps": self.best["steps"], "episodes": int(sent.meta.get("episodes", 0)),
                                            "updates": sent.param_version, "eval_epoch": self.best["epoch"]}})
        self.books.event("best", **self.best)
        return True

    # ------------------------------------------------------------- loop
    @property
    def elapsed(self) -> float:
        return self.clock.elapsed

    def budget_reached(self) -> bool:
        return self.clock.reached(self.steps)

    def step(self, timeout_ms: int = 50, max_messages: int = 64) -> bool:
        """Drain messages, update once if the core can, publish, log, checkpoint. False once done."""
        got = 0
        msg = self.transport.recv(0)
        while msg is not None and got < max_messages:
            self.handle(msg)
            got += 1
            msg = self.transport.recv(0)
        if msg is not None:
            self.handle(msg)
        updated = self.core.update()
        if not got and not updated and timeout_ms:
            msg = self.transport.recv(timeout_ms)
            if msg is not None:
                self.handle(msg)
        self._count_transport_drops()
        self.publish()
        self.request_eval()
        if self.core.updates - self._last_ckpt_updates >= self.cfg.train.checkpoint_every:
            self.checkpoint()
        self._maybe_log()
        return not (self.stop_requested or self.budget_reached())

    def _eval_text(self) -> str:
        if not self.eval_history:
            return "no evaluation yet"
        last, metric = self.eval_history[-1], self.cfg.train.best_metric
        name = metric.removeprefix("mean_").replace("_", " ")
        if last.get(metric, "") == "":
            return f"last eval waiting {last['mean_waiting_time']:.2f} s (epoch {last['epoch']})"
        unit = {"mean_delay": " s", "mean_waiting_time": " s"}.get(metric, "")
        best = (f"; best {self.best['value']:.2f}{unit} at epoch {self.best['epoch']}"
                if self.best.get("metric") == metric else "")
        busy = self.eval_skipped["evaluators_busy"] + self.eval_skipped["evaluators_down"]
        skipped = f"; {busy} epoch{'s' if busy > 1 else ''} skipped, evaluators busy" if busy else ""
        return f"eval {name} {last[metric]:.2f}{unit} (epoch {last['epoch']}{best}){skipped}"

    def _maybe_log(self, force: bool = False) -> None:
        now = time.monotonic()
        if not (force or self.books.progress_due(now)):
            return
        self._count_transport_drops()  # also what arrived since the last step (finish() logs last)
        self.books.progress(now, Progress(
            self.elapsed, self.steps, self.episodes, self.core.updates, self.dropped, self.core.metrics(),
            self.eval_history[-1] if self.eval_history else None, self.clock.text(self.steps), self._eval_text()))

    # ------------------------------------------------------------- checkpoints
    def checkpoint(self, emergency: str = "") -> Path:
        """ckpt_<updates>.pt with everything a resume needs, including each CSV's row count (what
        --resume rolls the CSVs back to). emergency: the error this checkpoint was written after
        (_crashed); kept in the checkpoint and its event. A failed write raises CheckpointError."""
        state = {**self.core.state_dict(),
                 "counters": {"steps": self.steps, "episodes": self.episodes, "updates": self.core.updates,
                              "eval_epoch": self.eval_epoch, "elapsed_s": self.elapsed,
                              "actor_episodes": {str(k): v for k, v in self.actor_episodes.items()},
                              "contributions": {str(k): v for k, v in self.contributions.items()},
                              "seq_gaps": self.seq_gaps},
                 "run_id": self.run_id, "config": self.cfg.to_toml(), "eval_history": self.eval_history,
                 "torch_rng": torch.get_rng_state(), "rng": self._rng_states(), "tables": self.rundir.row_counts()}
        if emergency:
            state["emergency"] = emergency
        path = self.rundir.save_checkpoint(state, self.core.updates)
        self.books.event("checkpoint", updates=self.core.updates, steps=self.steps, file=path.name,
                          time_s=round(self.elapsed, 2), **({"emergency": emergency} if emergency else {}))
        self._last_ckpt_updates = self.core.updates
        return path

    def _restore(self, state: dict[str, Any]) -> None:
        self.core.load_state_dict(state)
        c = state["counters"]
        self.steps, self.episodes, self.eval_epoch = int(c["steps"]), int(c["episodes"]), int(c["eval_epoch"])
        self.actor_episodes = {int(k): int(v) for k, v in c.get("actor_episodes", {}).items()}
        self.eval_history = list(state.get("eval_history", []))
        self.contributions = Counter({int(k): int(v) for k, v in c.get("contributions", {}).items()})
        if "torch_rng" in state:
            torch.set_rng_state(state["torch_rng"])
        if "rng" in state:
            self._set_rng_states(state["rng"])
        return float(c.get("elapsed_s", 0.0))  # the earlier segments' wall-clock

    def _rng_states(self) -> dict[str, str]:
        """Every random stream the learner draws from, as JSON text (a weights_only checkpoint holds
        strings, not numpy arrays or pickled objects). torch's state is stored beside it as a tensor."""
        py = random.getstate()
        name, keys, pos, has_gauss, cached = np.random.get_state()
        return {"python": json.dumps([py[0], list(py[1]), py[2]]),
                "numpy": json.dumps([name, keys.tolist(), int(pos), int(has_gauss), float(cached)]),
                **self.core.rng_states()}

    def _set_rng_states(self, states: dict[str, str]) -> None:
        if "python" in states:
            v, internal, gauss = json.loads(states["python"])
            random.setstate((v, tuple(internal), gauss))
        if "numpy" in states:
            name, keys, pos, has_gauss, cached = json.loads(states["numpy"])
            np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
        self.core.set_rng_states(states)

    @contextlib.contextmanager
    def finishing(self) -> Iterator[None]:
        """Wrap the training loop: finish() after it, on a stop signal (request_stop) and on Ctrl-C
        too, so nothing learned is lost; an unexpected error gets an emergency checkpoint and a
        `failed` event (_crashed), then goes on up (the launcher exits non-zero)."""
        try:
            yield
        except KeyboardInterrupt:
            self.books.log("interrupted: writing a final checkpoint")
            self.finish(why="interrupted")
            raise
        except Exception as e:
            self._crashed(e)
            raise
        self.finish()

    def request_stop(self, signal_name: str) -> None:
        """Stop after the current step (what wiring's SIGTERM / SIGINT handler calls): the loop
        ends between two steps, never inside an update, so finish() checkpoints a consistent state.
        Only flags: a signal handler must not write files or the terminal."""
        self.stopped_by = self.stopped_by or signal_name
        self.stop_requested = True

    def fail(self, reason: str) -> None:
        """The run cannot make progress: say why (log, events); the launcher exits non-zero."""
        self.failure = reason
        self.books.log(f"FAILED: {reason}")
        self.books.event("failed", why=reason, time_s=round(self.elapsed, 2))

    def _crashed(self, e: BaseException) -> None:
        """An error ended the training loop. Write an emergency checkpoint if the state is
        consistent: the error did not come from a checkpoint write (CheckpointError: the disk, not the
        state, is the problem) and every parameter is finite. Then the `failed` event with the reason,
        and the stop broadcast. Each step is best-effort (on a full disk the log may not take a line):
        the caller re-raises the original error."""
        reason = one_line(e)
        saved, why_not = None, ""
        if isinstance(e, CheckpointError):
            why_not = "the error was a checkpoint write"
        elif not all(bool(torch.isfinite(p).all()) for p in self.core.model.parameters()):
            why_not = "the parameters are not finite"
        else:
            try:
                saved = self.checkpoint(emergency=reason).name
            except Exception as e2:  # noqa: BLE001 - the original error is what goes on up
                why_not = f"it could not be written ({one_line(e2)})"
        self.failure = self.failure or f"the learner stopped on an error: {reason}"
        note = f"emergency checkpoint {saved}" if saved else f"no emergency checkpoint: {why_not}"
        with contextlib.suppress(Exception):
            self.books.log(f"FAILED: {reason}; {note}")
        with contextlib.suppress(Exception):
            self.books.event("failed", why=self.failure, error=reason, emergency_checkpoint=saved,
                              time_s=round(self.elapsed, 2))
        with contextlib.suppress(Exception):
            for _ in range(3):
                self.publish(stop=True)

    def finish(self, why: str | None = None) -> None:
        """Final checkpoint and a stop broadcast (actors exit when they see it); the `done` event
        says why the run ended: budget, signal (which one), interrupted, failed, or stopped."""
        why = why or ("failed" if self.failure else "signal" if self.stopped_by else
                      "budget" if self.budget_reached() else "stopped")
        if self.stopped_by:
            word = "interrupted" if self.stopped_by == "SIGINT" else "terminated"
            self.books.log(f"{word}: writing a final checkpoint ({self.stopped_by})")
        self._maybe_log(force=True)
        try:
            self.checkpoint()
        except CheckpointError as e:
            self._crashed(e)
            raise
        for _ in range(3):  # PUB/SUB may drop one message; actors that miss all three time out on their own
            self.publish(stop=True)
            time.sleep(0.05)
        self.books.event("done", why=why, **({"signal": self.stopped_by} if self.stopped_by else {}),
                          steps=self.steps, episodes=self.episodes, updates=self.core.updates,
                          seconds=round(self.elapsed, 2), dropped=dict(self.dropped), seq_gaps=self.seq_gaps,
                          eval_unanswered=sorted(self.evals.requests), time_s=round(self.elapsed, 2))
        self.books.log(f"done: {self.steps} steps, {self.episodes} episodes, {self.core.updates} updates in "
                       f"{self.elapsed:.1f} s; dropped {dict(self.dropped) or 'none'}; "
                       f"messages missing in sequence {self.seq_gaps}")
        self.rundir.close_sinks()
