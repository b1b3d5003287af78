"""Rewards as pure functions of the traffic measures of one decision step.

`delay_drop` is the paper's eq. 10. It telescopes: its undiscounted episode sum is D_0 - D_T
whatever the policy, so the other signals here are offered for tuned configs.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StepMeasures:
    delay: float  # D_t: accumulated waiting seconds of vehicles on incoming lanes, at the decision
    prev_delay: float  # D_{t-1}
    queue: int  # halting vehicles on incoming lanes at the decision
    wait_added: float  # waiting seconds added during the step (sum over its seconds of the queue)
    pressure: float  # vehicles on incoming minus vehicles on outgoing lanes of the junction


def reward(kind: str, m: StepMeasures) -> float:
    if kind == "delay_drop":
        return m.prev_delay - m.delay
    if kind == "queue":
        return -float(m.queue)
    if kind == "wait_added":
        return -m.wait_added
    if kind == "pressure":
        return -abs(m.pressure)
    raise ValueError(f"unknown reward {kind!r}; expected delay_drop, queue, wait_added or pressure")
