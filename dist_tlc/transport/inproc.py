"""In-process twin of the zmq endpoints for the single-process debug mode.

Every message goes through encode(), a byte copy and decode(), exactly like the network path,
so a bug in the wire format shows up in --debug too. No threads: plain deques, FIFO order.
"""
from __future__ import annotations

import collections
import logging
from typing import Any

from .messages import FINITE_KINDS, Limits, Message, channel_topic, decode_or_drop, encode

LOG = logging.getLogger("dist_tlc.transport")
Frames = list[bytes]


def _wire(msg: Message) -> Frames:
    # Copy, as a socket would: the sender may mutate its arrays right after.
    return [bytes(f) for f in encode(msg)]


class InProcLearner:
    def __init__(self, hub: "InProcHub") -> None:
        self._hub = hub
        self.dropped: collections.Counter[str] = collections.Counter()
        self.received = 0

    def recv(self, timeout_ms: int | None = 0) -> Message | None:
        """Next good message, or None at once when the queue is empty (nothing could fill it meanwhile)."""
        inbox = self._hub._to_learner
        while inbox:
            msg = decode_or_drop(inbox.popleft(), self._hub.run_id, self.dropped, self._hub.log,
                                 "learner", self._hub.finite_kinds, self._hub.limits)
            if msg is not None:
                self.received += 1
                return msg
        return None

    def publish(self, msg: Message, channel: str = "actors") -> None:
        channel_topic(channel)  # raises on an unknown channel
        frames = _wire(msg)
        for their_channel, queue in self._hub._to_actors.values():  # like PUB: only subscribers attached now
            if their_channel == channel:
                queue.append(frames)

    def close(self) -> None:
        self._hub._to_learner.clear()

    def __enter__(self) -> "InProcLearner":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class InProcActor:
    def __init__(self, hub: "InProcHub", actor_id: int, channel: str = "actors") -> None:
        channel_topic(channel)  # raises on an unknown channel
        self._hub, self.actor_id = hub, actor_id
        self.run_id: str | None = hub.run_id  # settable, as on ActorEndpoint
        self.dropped: collections.Counter[str] = collections.Counter()
        self._inbox: collections.deque[Frames] = collections.deque()
        hub._to_actors[actor_id] = (channel, self._inbox)

    def send(self, msg: Message) -> None:
        self._hub._to_learner.append(_wire(msg))

    def poll_params(self, timeout_ms: int = 0) -> Message | None:
        """Drain every pending params message and return only the newest (or None)."""
        newest = None
        while self._inbox:
            msg = decode_or_drop(self._inbox.popleft(), self.run_id, self.dropped,
                                 self._hub.log, "actor", ())
            if msg is not None and msg.kind != "params":
                self.dropped["unexpected_kind"] += 1
            elif msg is not None:
                newest = msg
        return newest

    def close(self) -> None:
        mine = self._hub._to_actors.get(self.actor_id)
        if mine is not None and mine[1] is self._inbox:
            del self._hub._to_actors[self.actor_id]

    def __enter__(self) -> "InProcActor":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class InProcHub:
    """One learner side and any number of actor sides sharing in-memory queues."""

    def __init__(self, run_id: str, log: logging.Logger = LOG,
                 finite_kinds: frozenset[str] = FINITE_KINDS, limits: Limits | None = None) -> None:
        self.run_id, self.log, self.finite_kinds = run_id, log, finite_kinds
        self.limits = limits  # what the learner side accepts of each kind (None: messages.DEFAULT_LIMITS)
        self._to_learner: collections.deque[Frames] = collections.deque()
        self._to_actors: dict[int, tuple[str, collections.deque[Frames]]] = {}  # id -> (channel, inbox)
        self._learner = InProcLearner(self)

    def learner_side(self) -> InProcLearner:
        return self._learner  # one learner per run, as with the bound zmq endpoint

    def actor_side(self, actor_id: int, channel: str = "actors") -> InProcActor:
        """A fresh actor side; reusing an id replaces the old one (like a restarted actor)."""
        return InProcActor(self, actor_id, channel)

    def inject(self, frames: list[Any]) -> None:
        """Queue raw frames for the learner, as a foreign or broken sender would (for tests)."""
        self._to_learner.append([bytes(f) for f in frames])
