"""Who is speaking to the learner, and in order: each sender's message sequence and liveness.

`Senders` is pure bookkeeping (no transport, no clock of its own: callers pass `now`), the
learner's first look at every decoded message before its kind's handler sees it:

- the processes the supervisor started under an id (`started`): a message under an id it runs
  must carry the incarnation of one of them (else `unknown_process`); ids it does not run (remote
  actors, the debug loop) are not bound;
- per sender, the (incarnation, seq) of the last message taken: a number not above it from the
  same process is a `duplicate`; a number that skips some counts them in `seq_gaps` (one actor
  process, one ordered TCP stream: a message lost in transit, or dropped undecodable by the
  transport, which should never happen); a new incarnation starts its own sequence;
- liveness (`last_seen`, `last_work`: what the supervisor's restart decisions read), credited by
  `heard` only to the newest process the supervisor started under an id (`current`).
"""
from __future__ import annotations


class Senders:
    def __init__(self, seq_gaps: int = 0):
        # ids the supervisor runs -> the incarnations of the processes it started under them, newest last
        self.processes: dict[int, list[int]] = {}
        self.last_seq: dict[int, tuple[int, int]] = {}  # sender id -> (incarnation, seq) of its last message taken
        self.seq_gaps = seq_gaps  # messages missing from a sender's sequence, over the whole run (checkpointed)
        self.last_seen: dict[int, float] = {}  # sender id -> when its last accepted message arrived
        self.last_work: dict[int, float] = {}  # actor id -> when its last gradients/transitions arrived

    def started(self, sender: int, incarnation: int) -> None:
        """The supervisor started a process under `sender` whose messages carry `incarnation`
        (a secret random number it handed the process): only that process keeps the id alive."""
        self.processes.setdefault(sender, []).append(incarnation)

    def admit(self, sender: int, incarnation: int, seq: int) -> str | None:
        """A message's place in its sender's sequence: a drop reason ("unknown_process",
        "duplicate"), or None, when it is the sender's newest (the gaps before it are counted)."""
        started = self.processes.get(sender)
        if started is not None and incarnation not in started:  # forged, or from no process of ours
            return "unknown_process"
        prev = self.last_seq.get(sender)
        if prev is not None and incarnation == prev[0]:
            if seq <= prev[1]:
                return "duplicate"
            self.seq_gaps += seq - prev[1] - 1
        self.last_seq[sender] = (incarnation, seq)
        return None

    def current(self, sender: int, incarnation: int) -> bool:
        """From the newest process the supervisor started under `sender`, or from an id it does not run."""
        started = self.processes.get(sender)
        return started is None or incarnation == started[-1]

    def heard(self, sender: int, now: float, work: bool) -> None:
        """An accepted message from the current process (`work`: gradients or transitions)."""
        self.last_seen[sender] = now
        if work:
            self.last_work[sender] = now

    def last_heard(self, sender: int, since: float) -> float:
        """When `sender` was last heard, but not before `since` (its process's start)."""
        return max(self.last_seen.get(sender, since), since)

    def worked_since(self, sender: int, since: float) -> bool:
        """Did `sender` send work at or after `since` (its process's start)?"""
        return self.last_work.get(sender, 0.0) >= since
