"""The run's books: what the learner writes down about a run, none of what it decides.

`Books` holds the run directory's records for the learner: episodes.csv and eval.csv rows, the
metrics.csv row and progress line every train.log_every_seconds, log lines (the evaluation line
on the terminal at most once per log interval) and events. `Clock` is the run's wall clock across
resumed segments and its budgets (train.max_steps, train.max_minutes), with the progress line's
share and time left; `Drops` counts what the learner and its transport refused, by reason. None
of them sees a message, a model or the transport.
"""
from __future__ import annotations

import math
import time
from collections import Counter, deque
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from .config import TrainConfig
from .rundir import RunDir

# metrics.csv has the same columns from its first row on (a CSV cannot grow columns later)
TRAIN_EPISODE_METRICS = ("train/mean_reward", "train/mean_waiting_time", "train/mean_queue", "train/mean_delay")
EVAL_METRICS = ("eval/epoch", "eval/mean_waiting_time", "eval/mean_queue", "eval/mean_reward", "eval/mean_delay")
# an episode's figures the learner averages (logs, metrics.csv, eval history); mean_delay is the
# network-wide one (docs/design.md); episodes reported by older actors may lack it
SUMMARY = ("mean_waiting_time", "mean_queue", "mean_reward", "mean_delay")
# episodes.csv: the columns of an actor's episode report it keeps, after the learner's counters
EPISODE_COLUMNS = ("seed", "mean_queue", "mean_waiting_time", "mean_time_loss", "vehicles_finished", "mean_reward",
                   "teleports", "sim_error", "mean_delay", "vehicles_pending")


def minutes(seconds: float) -> str:
    return f"{seconds / 60.0:.0f} min" if seconds >= 90 else f"{seconds:.0f} s"


def mean_of(rows: Sequence[Mapping[str, Any]], key: str) -> float | str:
    """The mean of `key` over the rows that have it; '' (an empty CSV cell) when none does."""
    values = [float(r[key]) for r in rows if key in r and r[key] != ""]
    return float(np.mean(values)) if values else ""


class Clock:
    """The run's wall clock (this segment plus `elapsed_before`, the earlier segments of a resumed
    run) and its budgets: `reached` once train.max_steps or train.max_minutes is spent, and
    `text` for the progress line, the share of whichever runs out first and the time it leaves."""

    def __init__(self, train: TrainConfig, elapsed_before: float = 0.0, steps: int = 0):
        self.train, self.elapsed_before = train, elapsed_before
        self.t0 = time.monotonic()
        # what was spent when this segment began: the time left is estimated from this segment's pace
        self.start_share = max((elapsed_before / (60.0 * train.max_minutes)) if train.max_minutes else 0.0,
                               (steps / train.max_steps) if train.max_steps else 0.0)

    @property
    def elapsed(self) -> float:
        return self.elapsed_before + time.monotonic() - self.t0

    def reached(self, steps: int) -> bool:
        t = self.train
        if t.max_steps and steps >= t.max_steps:
            return True
        return bool(t.max_minutes and self.elapsed >= 60.0 * t.max_minutes)

    def text(self, steps: int) -> str:
        """' | 43% of 30 min, ~17 min left': the share of the budget that will run out first."""
        t, shares = self.train, []
        elapsed = self.elapsed
        if t.max_minutes:
            shares.append((elapsed / (60.0 * t.max_minutes), f"{t.max_minutes:g} min"))
        if t.max_steps:
            shares.append((steps / t.max_steps, f"{t.max_steps} steps"))
        if not shares:
            return ""
        share, of = max(shares)
        spent = elapsed - self.elapsed_before
        started = min(self.start_share, share)  # a resumed run: what was left when this segment began
        eta = spent * (1.0 - share) / (share - started) if share > started + 1e-6 else None
        left = "" if eta is None or share >= 1 else f", ~{minutes(eta)} left"
        # floored: 99.6% with 5 s to go reads 99%, not 100% with time left
        return f" | {math.floor(100.0 * min(share, 1.0)):.0f}% of {of}{left}"


class Drops:
    """What was refused, by reason (`counts`: metrics.csv's train/dropped, the done event): the
    learner's own drops and the transport's (undecodable, over a cap, another run's). A log line
    at a reason's 1st, 10th, 100th, 1000th and every 10000th."""

    def __init__(self, books: "Books"):
        self.books = books
        self.counts: Counter[str] = Counter()
        self._transport: Counter[str] = Counter()  # the transport's drops already in counts

    def add(self, reason: str, n: int, what: str) -> None:
        before = self.counts[reason]
        self.counts[reason] = after = before + n
        if any(before < m <= after for m in (1, 10, 100, 1000)) or after // 10000 > before // 10000:
            self.books.log(f"dropped {what}: {reason} (x{after} so far)")

    def add_transport(self, dropped: Mapping[str, int]) -> None:
        """The transport's running counts by reason (its `dropped`): what is new since the last call joins."""
        for reason, n in list(dropped.items()):
            new = n - self._transport[reason]
            self._transport[reason] = n
            if new > 0:
                self.add(reason, new, "messages the transport refused")


@dataclass
class Progress:
    """What one metrics.csv row and progress line say (Books.progress)."""
    elapsed: float
    steps: int
    episodes: int
    updates: int
    dropped: Mapping[str, int]
    core: Mapping[str, float]  # the core's metrics() (its metric_names)
    last_eval: Mapping[str, Any] | None  # the newest epoch's evaluation summary, if any
    budget: str  # Clock.text
    evaluation: str  # the line's evaluation part: the last evaluation and the best


class Books:
    """episodes.csv, eval.csv, metrics.csv, log.txt and events.jsonl of one run, as the learner
    keeps them. metric_names: the core's metrics.csv columns (fixed by the first row)."""

    RECENT_EPISODES = 20  # the training figures of the progress line average the last ones

    def __init__(self, rundir: RunDir, echo: bool, log_every_seconds: float, metric_names: Sequence[str],
                 steps: int = 0, updates: int = 0):
        self.rundir, self.echo, self.log_every_seconds = rundir, echo, log_every_seconds
        self.metric_names = tuple(metric_names)
        self.recent: deque[dict] = deque(maxlen=self.RECENT_EPISODES)
        self._last_log = time.monotonic()
        self._mark = (steps, updates, time.monotonic())  # steps, updates and when, at the last progress row
        self._last_echo = -float("inf")  # when a throttled line (log_throttled) last reached the terminal

    # ------------------------------------------------------------- lines and events
    def log(self, line: str, echo: bool = True) -> None:
        """log.txt; also the terminal if the learner echoes and `echo`."""
        self.rundir.log(line, echo=self.echo and echo)

    def log_throttled(self, line: str) -> None:
        """log.txt; the terminal at most once per log interval (the progress line carries the rest)."""
        self.rundir.log(line, echo=self.echo and self._echo_due())

    def _echo_due(self) -> bool:
        now = time.monotonic()
        if now - self._last_echo < self.log_every_seconds:
            return False
        self._last_echo = now
        return True

    def event(self, kind: str, **fields: Any) -> None:
        self.rundir.event(kind, **fields)

    # ------------------------------------------------------------- tables
    def episode(self, counters: Mapping[str, Any], ep: Mapping[str, Any]) -> None:
        """One actor's episode report `ep`: its episodes.csv row after the learner's `counters`
        (episodes, steps, updates, actor_id, param_version), and the progress line's average."""
        self.recent.append(dict(ep))
        self.rundir.append_row("episodes", {**counters, **{k: ep.get(k, "") for k in EPISODE_COLUMNS}})

    def eval_rows(self, rows: Sequence[dict], seconds: float, extra: Mapping[str, Any], elapsed: float) -> float:
        """An evaluator's rows for one epoch into eval.csv; returns the last row's time_s: the run's
        wall-clock when the evaluated parameters were published (learning speed), `elapsed` where
        a row does not say."""
        time_s = round(elapsed, 2)
        for r in rows:
            time_s = r.pop("params_elapsed_s", round(elapsed, 2))
            self.rundir.append_row("eval", {"time_s": time_s, "eval_seconds": round(seconds, 2), **r, **extra})
        return time_s

    def progress_due(self, now: float) -> bool:
        return now - self._last_log >= self.log_every_seconds

    def progress(self, now: float, p: Progress) -> dict[str, Any]:
        """The metrics.csv row and the progress line; returns the row."""
        steps0, upd0, t0 = self._mark
        dt = max(now - t0, 1e-9)
        row = {"time_s": round(p.elapsed, 2), "train/steps": p.steps, "train/episodes": p.episodes,
               "train/updates": p.updates, "perf/steps_per_s": (p.steps - steps0) / dt,
               "perf/updates_per_s": (p.updates - upd0) / dt,
               "train/dropped": sum(p.dropped.values()), "train/dropped_stale": p.dropped.get("stale", 0)}
        row.update({k: "" for k in (*TRAIN_EPISODE_METRICS, *self.metric_names, *EVAL_METRICS)})
        if self.recent:
            for k in SUMMARY:
                row[f"train/{k}"] = mean_of(list(self.recent), k)
        row.update(p.core)
        if p.last_eval is not None:
            row["eval/epoch"] = p.last_eval["epoch"]
            for k in SUMMARY:
                row[f"eval/{k}"] = p.last_eval.get(k, "")
        self.rundir.append_row("metrics", row)
        self.log(f"steps {p.steps} ({row['perf/steps_per_s']:.1f}/s) | episodes {p.episodes} | "
                 f"updates {p.updates} ({row['perf/updates_per_s']:.1f}/s){p.budget} | {p.evaluation}")
        self._last_log = now
        self._mark = (p.steps, p.updates, now)
        return row
