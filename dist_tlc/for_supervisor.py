"""What the Supervisor (wiring.py) reads of a learner and tells it, and nothing more (`ForSupervisor`,
made by `Learner.for_supervisor()`; tests/test_supervisor.py drives a Supervisor with a fake of it).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the learner imports this module
    from .learner import Learner


class ForSupervisor:
    """What the Supervisor (wiring.py) reads of a learner and tells it, and nothing more: the
    processes it starts, when each was last heard and last sent work, the evaluators and their
    losses, where an actor's episodes go on, and whether anyone has made a decision yet."""

    def __init__(self, learner: Learner):
        self._learner = learner

    @property
    def evaluator_ids(self) -> list[int]:
        return self._learner.evaluation.pool.ids

    def first_episode(self, actor_id: int) -> int:
        """The episode a (re)started actor begins with: its episodes so far (its seed stream goes on)."""
        return self._learner.actor_episodes.get(actor_id, 0)

    def started(self, actor_id: int, incarnation: int) -> None:
        self._learner.process_started(actor_id, incarnation)

    def last_heard(self, actor_id: int, since: float) -> float:
        return self._learner.senders.last_heard(actor_id, since)

    def worked_since(self, actor_id: int, since: float) -> bool:
        return self._learner.senders.worked_since(actor_id, since)

    def evaluator_lost(self, eid: int, down: bool = False) -> None:
        self._learner.evaluator_lost(eid, down)

    def decided(self) -> bool:
        """Has any actor's decision been taken (counted in the step budget) yet?"""
        return self._learner.steps > 0

    def time_s(self) -> float:
        return round(self._learner.elapsed, 2)
