"""How the learner's parameters go out (`Publisher`): when a broadcast is due, and the actors' copy
in `transport.param_dtype` (`on_the_wire`: float16 where that loses nothing); and which work may
come back to them (`work_refusal`: the learner's token, echoed).

A broadcast goes out every `train.publish_every` updates, and at least every `EVERY_SECONDS` so
that late or restarted actors get parameters; the stop broadcast goes to every evaluator too, as
the learner holds it (float32).
"""
from __future__ import annotations

import time
from typing import Callable, Iterable

import numpy as np

from .transport import Message


def on_the_wire(msg: Message, param_dtype: str) -> Message:
    """The actors' copy of a broadcast in `param_dtype`. float16 halves the bytes; an array with a
    value beyond float16's range (65504) goes as float32 rather than as inf."""
    if param_dtype == "float32":
        return msg
    arrays = {}
    for name, a in msg.arrays.items():
        with np.errstate(over="ignore"):  # an out-of-range value becomes inf: checked next
            half = a.astype(np.float16) if a.dtype == np.float32 else a
        arrays[name] = half if half is a or np.isfinite(half).all() else a
    return Message(msg.kind, msg.run_id, msg.actor_id, msg.param_version, meta=msg.meta, arrays=arrays)


class Publisher:
    """The learner's parameter broadcasts: `send(msg, channel)` publishes one (the transport's)."""

    EVERY_SECONDS = 1.0  # also re-publish on a timer so late or restarted actors get parameters

    def __init__(self, send: Callable[[Message, str], None], publish_every: int, param_dtype: str):
        self.send, self.publish_every, self.param_dtype = send, publish_every, param_dtype
        self.version = -1  # the updates of the last broadcast
        self.at = 0.0  # and when it went out (time.monotonic)

    def publish(self, updates: int, message: Callable[[], Message], evaluator_channels: Callable[[], Iterable[str]],
                force: bool = False, stop: bool = False) -> None:
        """Broadcast `message()` (the parameters at `updates`) if due, forced, or the stop broadcast."""
        now = time.monotonic()
        due = updates - self.version >= self.publish_every
        if not (force or stop or due or now - self.at >= self.EVERY_SECONDS):
            return
        msg = message()
        self.send(on_the_wire(msg, self.param_dtype), "actors")
        if stop:  # each evaluator listens on its own channel
            for channel in evaluator_channels():
                self.send(msg, channel)
        self.version, self.at = updates, now


def work_refusal(msg: Message, max_steps: int, on_policy: bool, incarnation: str) -> str | None:
    """Why the work in `msg` may not reach the core (None: it may; the core checks the rest): more
    decisions than one message of its algorithm holds, or on-policy work (a gradient) computed
    against the parameters of a learner other than `incarnation` (the token every broadcast
    carries); off-policy data (transitions) stays valid across a restart."""
    if msg.meta.get("steps", 0) > max_steps:
        return "steps_out_of_range"
    if on_policy and msg.meta.get("learner") != incarnation:
        return "other_learner"
    return None
