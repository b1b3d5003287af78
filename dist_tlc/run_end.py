"""How a learner's run ends, and what it says then (`RunEnd`; `Learner.finishing` wraps the loop):

- a stop signal (`request_stop`): only flags, so that the loop ends between two steps, never inside
  an update, and the final checkpoint holds a consistent state;
- a failure (`fail`): the run cannot make progress;
- an error in the loop (`crashed`): said after the emergency checkpoint was written, or why none was
  (checkpoints.emergency_checkpoint);
- the end (`why`, `done`): budget, signal (which one), interrupted, failed or stopped, in the `done`
  event and the log's last line.

Every word goes to the run's books; the learner writes the checkpoints and the stop broadcast.
"""
from __future__ import annotations

import contextlib
from typing import Mapping

from .books import Books, Clock


class RunEnd:
    def __init__(self, books: Books, clock: Clock):
        self.books, self.clock = books, clock
        self.stop_requested = False
        self.stopped_by: str | None = None  # the signal that asked for the stop (request_stop), if one did
        self.failure: str | None = None  # set by fail(): the run ended because it could not make progress

    def request_stop(self, signal_name: str) -> None:
        """Only flags: a signal handler must not write files or the terminal."""
        self.stopped_by = self.stopped_by or signal_name
        self.stop_requested = True

    def fail(self, reason: str) -> None:
        """The run cannot make progress: say why (log, events)."""
        self.failure = reason
        self.books.log(f"FAILED: {reason}")
        self.books.event("failed", why=reason, time_s=round(self.clock.elapsed, 2))

    def crashed(self, reason: str, saved: str | None, why_not: str) -> None:
        """An error (`reason`) ended the loop: the `failed` log line and event, with the emergency
        checkpoint `saved` or why there is none. Best-effort: on a full disk the log may not take a
        line, and the caller re-raises the original error."""
        self.failure = self.failure or f"the learner stopped on an error: {reason}"
        note = f"emergency checkpoint {saved}" if saved else f"no emergency checkpoint: {why_not}"
        with contextlib.suppress(Exception):
            self.books.log(f"FAILED: {reason}; {note}")
        with contextlib.suppress(Exception):
            self.books.event("failed", why=self.failure, error=reason, emergency_checkpoint=saved,
                             time_s=round(self.clock.elapsed, 2))

    def why(self, budget_reached: bool) -> str:
        """Why the run ends, where the caller does not say."""
        return "failed" if self.failure else "signal" if self.stopped_by else "budget" if budget_reached else "stopped"

    def stopping(self) -> None:
        """Before the final checkpoint: the log's word for a signal's stop."""
        if self.stopped_by:
            word = "interrupted" if self.stopped_by == "SIGINT" else "terminated"
            self.books.log(f"{word}: writing a final checkpoint ({self.stopped_by})")

    def done(self, why: str, steps: int, episodes: int, updates: int, dropped: Mapping[str, int], seq_gaps: int,
             eval_unanswered: list[int]) -> None:
        """The `done` event and the log's last line, with the run's counters."""
        self.books.event("done", why=why, **({"signal": self.stopped_by} if self.stopped_by else {}),
                         steps=steps, episodes=episodes, updates=updates,
                         seconds=round(self.clock.elapsed, 2), dropped=dict(dropped), seq_gaps=seq_gaps,
                         eval_unanswered=eval_unanswered, time_s=round(self.clock.elapsed, 2))
        self.books.log(f"done: {steps} steps, {episodes} episodes, {updates} updates in "
                       f"{self.clock.elapsed:.1f} s; dropped {dict(dropped) or 'none'}; "
                       f"messages missing in sequence {seq_gaps}")
