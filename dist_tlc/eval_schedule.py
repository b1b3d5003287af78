"""Evaluation on a schedule: which epochs are evaluated, by which evaluator, and what is kept.

`EvalPool` is the books of the requests (who evaluates which epoch; pure bookkeeping, no clock of
its own). `EvalSchedule` is what the learner asks of evaluation: an epoch ended
(`epoch_ended`: requested every train.eval_every_epochs, the others recorded as not requested),
send what is due (`send_due`), an evaluator was heard from or lost (`seen`, `lost`), an answer
arrived (`answer`: eval.csv, the history, the `eval` event, checkpoints/best.pt). It keeps the
evaluation history (checkpointed by the learner), the best epoch and the skipped epochs, and
says the progress line's evaluation part (`text`).
"""
from __future__ import annotations

import bisect
import math
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import torch

from .books import SUMMARY, Books, Clock, mean_of
from .config import Config
from .events import evaluator_id, evaluator_index, is_evaluator
from .rundir import RunDir
from .transport import Message
from .transport.messages import evaluator_channel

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
        if not evaluator_ids or not all(map(is_evaluator, evaluator_ids)):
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


class EvalSchedule:
    """The learner's evaluation: requests (an EvalPool over `n_evaluators` evaluators, ids
    events.evaluator_id(0), (1), ...), their answers, the history sorted by epoch, and checkpoints/best.pt. publish(message,
    channel) is how a request goes out; clock gives the run's time for events."""

    def __init__(self, cfg: Config, books: Books, rundir: RunDir, run_id: str, clock: Clock, n_evaluators: int,
                 repeat_seconds: float, publish: Callable[[Message, str], None], history: Sequence[dict] = ()):
        self.cfg, self.books, self.rundir, self.run_id, self.clock, self.publish = cfg, books, rundir, run_id, clock, publish
        self.pool = EvalPool([evaluator_id(i) for i in range(n_evaluators)], repeat_seconds)
        self.history: list[dict] = list(history)  # one summary per evaluated epoch, sorted by epoch
        self.skipped: Counter[str] = Counter()  # why -> epochs not evaluated (eval_skipped events)
        self.best = rundir.read_best()  # {"epoch", "metric", "value", ...} of checkpoints/best.pt
        self.worse_by: float | None = None  # the last answer against epoch 0's (warm_start.keep_rearm)
        every = cfg.train.eval_every_epochs
        if cfg.train.eval_every_episodes and every > 1:
            books.log(f"evaluating epochs {every}, {2 * every}, ... (train.eval_every_epochs = {every}); "
                      "the others are not requested (events.jsonl: eval_skipped, not_requested)")

    # ------------------------------------------------------------- requests
    def epoch_ended(self, epoch: int, snapshot: Callable[[], Message]) -> None:
        """Epoch `epoch` ended: if train.eval_every_epochs asks for it, snapshot() (the parameters
        as they are now) waits for a free evaluator; else, and for an epoch it supersedes while
        every evaluator is busy, an eval_skipped event says why."""
        if epoch % self.cfg.train.eval_every_epochs:
            self._not_done(epoch, "not_requested")
            return
        superseded = self.pool.submit(epoch, snapshot())
        if superseded is not None:
            down = len(self.pool.down) == len(self.pool.ids)
            self._not_done(superseded, "evaluators_down" if down else "evaluators_busy", superseded_by=epoch)

    def send_due(self, now: float) -> None:
        """What EvalPool says is due: a waiting request to a free evaluator, on that evaluator's
        channel, and a request unanswered for repeat_seconds again to the evaluator it went to."""
        for eid, request in self.pool.due(now):
            self.publish(request, self.pool.channel(eid))

    def _not_done(self, epoch: int, why: str, **fields: Any) -> None:
        self.skipped[why] += 1
        self.books.event("eval_skipped", epoch=epoch, why=why, **fields, time_s=round(self.clock.elapsed, 2))
        if why != "not_requested":  # by design, every epoch but each k-th: the event is enough
            n = len(self.pool.ids)
            self.books.log(f"epoch {epoch} is not evaluated: {'the' if n > 1 else 'the one'} evaluator"
                           f"{'s were' if n > 1 else ' was'} {why.removeprefix('evaluators_')} when epoch "
                           f"{fields.get('superseded_by')} ended (train.evaluators = {n})", echo=False)

    def channels(self) -> list[str]:
        """Every evaluator's channel (the stop broadcast goes to each)."""
        return [self.pool.channel(eid) for eid in self.pool.ids]

    def unanswered(self) -> list[int]:
        """Requested epochs still being evaluated, or waiting."""
        return sorted(self.pool.requests)

    def in_flight(self) -> set[int]:
        """Epochs an evaluator is running now."""
        return {a.epoch for a in self.pool.assigned.values()}

    # ------------------------------------------------------------- evaluators
    def seen(self, eid: int, incarnation: int) -> None:
        """A message from evaluator `eid` under process `incarnation` (EvalPool.seen)."""
        lost = self.pool.seen(eid, incarnation)
        if lost is not None:
            self.books.log(f"evaluator {evaluator_index(eid)} is a new process: epoch {lost}, which the "
                           "old one had, goes to the next free evaluator", echo=False)

    def lost(self, eid: int, down: bool = False) -> None:
        """Evaluator `eid`'s process is gone (restarted, or left `down`): the epoch it was
        evaluating goes to the next free evaluator."""
        epoch = self.pool.lost(eid, down)
        if epoch is not None:
            self.books.log(f"epoch {epoch}, which evaluator {evaluator_index(eid)} had, goes to the next free "
                           "evaluator", echo=False)

    # ------------------------------------------------------------- answers
    def answer(self, msg: Message) -> str | None:
        """An evaluator's rows for one epoch; a drop reason, or None when taken. Results may come in
        any order (several evaluators, a re-assigned request): the history stays sorted by epoch,
        best.pt is decided by value, then by the earlier epoch, and a second answer for one epoch
        is dropped, never recorded twice."""
        epoch = msg.meta.get("epoch", 0)
        sent = self.pool.result(msg.actor_id, epoch)
        if sent is None:
            return "eval_not_in_flight"
        rows = msg.meta.get("rows", [])
        self.worse_by = None
        index = evaluator_index(msg.actor_id)
        many = len(self.pool.ids) > 1
        extra: dict[str, Any] = {}  # columns that exist only when they say something (k = 1, N = 1: as before)
        if many:
            extra["evaluator"] = index
        if self.cfg.train.eval_every_epochs > 1:
            extra["eval_every_epochs"] = self.cfg.train.eval_every_epochs
        time_s = self.books.eval_rows(rows, msg.meta.get("seconds", 0.0), extra, self.clock.elapsed)
        if rows:
            summary = {"epoch": msg.meta.get("epoch"), "param_version": msg.param_version,
                       **{k: mean_of(rows, k) for k in SUMMARY}}
            bisect.insort(self.history, summary, key=lambda h: int(h.get("epoch") or 0))
            self.books.event("eval", **summary, episodes=len(rows), evaluator=index, time_s=time_s)
            self.worse_by = self._worse_by(summary)
            new_best = self.keep_if_best(summary, len(rows), sent)
            delay = f", delay {summary['mean_delay']:.2f} s" if summary["mean_delay"] != "" else ""
            by = f", evaluator {index}" if many else ""
            # at most one evaluation line per log interval on the terminal (log.txt has every one;
            # the progress line carries the last and the best)
            self.books.log_throttled(
                f"eval epoch {summary['epoch']} (params v{msg.param_version}{by}): waiting "
                f"{summary['mean_waiting_time']:.2f} s, queue {summary['mean_queue']:.2f}{delay}, "
                f"reward {summary['mean_reward']:.3f}{' (best so far: checkpoints/best.pt)' if new_best else ''}")
        return None

    def _worse_by(self, summary: dict[str, Any]) -> float | None:
        """How much worse the evaluations up to `summary` are than epoch 0's (a warm-started run's:
        the cloned policy before any RL, the teacher's level), as a fraction of it (negative:
        better): the median of the last warm_start.keep_rearm_evals evaluations after epoch 0, up to
        and with `summary`. None for epoch 0 itself, before its result is in, before there are that
        many, or for a figure that is missing."""
        metric, n = self.cfg.train.best_metric, self.cfg.warm_start.keep_rearm_evals
        epoch = int(summary.get("epoch") or 0)
        first = self.history[0] if self.history else {}
        ref = first.get(metric) if int(first.get("epoch") or 0) == 0 else None
        if epoch == 0 or ref in (None, "") or not float(ref):
            return None
        earlier = [h for h in self.history if 0 < int(h.get("epoch") or 0) < epoch]  # the history is sorted by epoch
        values = [h.get(metric) for h in [*earlier, summary][-n:]]
        if len(values) < n or any(v in (None, "") for v in values):
            return None
        value = float(np.median([float(v) for v in values]))
        gap = (float(ref) - value) if metric in HIGHER_IS_BETTER else (value - float(ref))
        return gap / abs(float(ref))

    def keep_if_best(self, summary: dict[str, Any], n_episodes: int, sent: Message) -> bool:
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

    def text(self) -> str:
        """The progress line's evaluation part: the last evaluation, the best, the epochs skipped."""
        if not self.history:
            return "no evaluation yet"
        last, metric = self.history[-1], self.cfg.train.best_metric
        name = metric.removeprefix("mean_").replace("_", " ")
        if last.get(metric, "") == "":
            return f"last eval waiting {last['mean_waiting_time']:.2f} s (epoch {last['epoch']})"
        unit = {"mean_delay": " s", "mean_waiting_time": " s"}.get(metric, "")
        best = (f"; best {self.best['value']:.2f}{unit} at epoch {self.best['epoch']}"
                if self.best.get("metric") == metric else "")
        busy = self.skipped["evaluators_busy"] + self.skipped["evaluators_down"]
        skipped = f"; {busy} epoch{'s' if busy > 1 else ''} skipped, evaluators busy" if busy else ""
        return f"eval {name} {last[metric]:.2f}{unit} (epoch {last['epoch']}{best}){skipped}"
