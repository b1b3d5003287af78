"""The in-training evaluator (paper protocol): when the learner asks for epoch k, run the greedy
policy of that epoch's parameters for `eval_episodes` episodes on the held-out evaluation seeds
and send the rows back. The episodes are `episodes.run_episodes`, the loop `dist-tlc evaluate`
runs, so training-time rows carry the same columns. Runs as its own process (one of
`train.evaluators`, each with its own id, broadcast channel and simulation), or shares the
actor's env in the debug mode.

Which evaluator runs which epoch is the learner's decision (eval_schedule.EvalPool): it sends a request
only to a free evaluator, on that evaluator's own channel, and repeats it until the answer
arrives. So an evaluator evaluates whatever epoch it is sent, older or newer than its last one,
and only ignores the repeats of an epoch it has already answered."""
from __future__ import annotations

import time
from typing import Any, Callable

from torch import nn

from .config import Config
from .episodes import run_episodes
from .events import EVALUATOR_ID, is_evaluator
from .models import load_arrays
from .policy import GreedyPolicy
from .transport import Message
from .transport.messages import ActorTransport, new_incarnation

__all__ = ["EVALUATOR_ID", "Evaluator", "eval_seeds"]


def eval_seeds(cfg: Config) -> list[int]:
    return [cfg.train.eval_seed + j for j in range(cfg.train.eval_episodes)]


class EvaluationAbandoned(Exception):
    """Raised between two decisions of an evaluation when the evaluator is to stop."""


class Evaluator:
    def __init__(self, cfg: Config, model: nn.Module, env: Any, transport: ActorTransport, run_id: str,
                 env_free: Callable[[], bool] = lambda: True, last_epoch: int = -1, evaluator_id: int = EVALUATOR_ID,
                 incarnation: int | None = None):
        """last_epoch: epochs up to it were answered before (a resumed debug run) and are ignored.
        evaluator_id: EVALUATOR_ID or below (events.evaluator_id); the id its messages carry.
        incarnation: the number its messages carry (the supervisor's; None: drawn here)."""
        if not is_evaluator(evaluator_id):
            raise ValueError(f"evaluator_id {evaluator_id} is an actor's id; evaluators have ids <= {EVALUATOR_ID}")
        self.cfg, self.model, self.env, self.transport, self.run_id = cfg, model, env, transport, run_id
        self.policy = GreedyPolicy(model, name=f"{cfg.train.algo}-{cfg.env.observation}")
        self.env_free = env_free
        self.evaluator_id = evaluator_id
        self.last_epoch = last_epoch
        self.answered: set[int] = set()  # epochs this process evaluated: their repeated requests are ignored
        self.pending: Message | None = None
        self.stopped = False
        self.seq = 0
        self.incarnation = incarnation if incarnation is not None else new_incarnation()
        self._last_sent = 0.0
        self._should_stop: Callable[[], bool] = lambda: False  # run()'s, also read between decisions
        # run(): the channel is also polled between decisions (a request or the stop; requests are
        # rare and small in number, so every decision); step() alone (the debug mode) does not
        self._look_between = False
        self._busy: int | None = None  # the epoch being evaluated: its repeated requests are not new

    def _send(self, kind: str, param_version: int, meta: dict) -> None:
        self.seq += 1
        self.transport.send(Message(kind, self.run_id, self.evaluator_id, param_version,
                                    meta={**meta, "seq": self.seq, "incarnation": self.incarnation}))
        self._last_sent = time.monotonic()

    def heartbeat(self) -> None:
        """Tell the supervisor the evaluator is alive (while idle, and during long network episodes)."""
        if time.monotonic() - self._last_sent >= self.cfg.transport.heartbeat_seconds:
            self._send("heartbeat", -1, {})

    def step(self, timeout_ms: int = 0) -> bool:
        """Run an evaluation if one is due and the env is free; True if one ran."""
        msg = self.transport.poll_params(timeout_ms)
        if msg is not None:
            self._take(msg)
        if self.pending is None or not self.env_free():
            return False
        msg, self.pending = self.pending, None
        load_arrays(self.model, msg.arrays)
        t0 = time.monotonic()
        epoch = int(msg.meta["eval_epoch"])
        self._busy = epoch
        try:
            rows = run_episodes(self.env, self.policy, eval_seeds(self.cfg), on_step=self._between_decisions)
        finally:
            self._busy = None
        for row in rows:
            row.update(epoch=epoch, param_version=msg.param_version, train_steps=msg.meta.get("steps", 0),
                       train_episodes=msg.meta.get("episodes", 0), params_elapsed_s=msg.meta.get("elapsed_s", 0.0))
        self.answered.add(epoch)
        self._send("eval", msg.param_version, {"rows": rows, "epoch": epoch, "seconds": time.monotonic() - t0})
        return True

    def _take(self, msg: Message) -> None:
        """A broadcast on this evaluator's channel: the stop, or a request held in `pending` until
        the env is free (not one already answered, nor a repeat of the epoch being evaluated)."""
        self.stopped = bool(msg.meta.get("stop"))
        epoch = int(msg.meta.get("eval_epoch", 0))
        # a stop broadcast carries parameters too, but nobody would read their evaluation
        if (not self.stopped and epoch > self.last_epoch and epoch not in self.answered and epoch != self._busy
                and msg.arrays):
            self.pending = msg

    def _between_decisions(self) -> None:
        self.heartbeat()
        if self._should_stop():  # e.g. the learner died: a network evaluation can take minutes
            raise EvaluationAbandoned
        if self._look_between:  # the learner's stop too (run()), instead of after the episodes
            msg = self.transport.poll_params(0)
            if msg is not None:
                self._take(msg)
                if self.stopped:
                    raise EvaluationAbandoned

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> None:
        """Evaluate what the learner asks until it says stop or `should_stop()`; both are also read
        between the decisions of an evaluation, which is then abandoned unsent."""
        self._should_stop = should_stop
        self._look_between = True
        try:
            while not self.stopped and not should_stop():
                self.step(timeout_ms=200)
                self.heartbeat()
        except EvaluationAbandoned:
            return
