"""Rewards as pure functions of the traffic measures of one decision step, and their registry.

`REWARDS` is the one place a reward name exists: the env looks rewards up here and config
validation offers its keys. `delay_drop` is the paper's eq. 10. It telescopes: its undiscounted
episode sum is D_0 - D_T whatever the policy, so the other signals here are offered for tuned
configs. To add one:

    @register_reward("long_queue")
    def long_queue(m: StepMeasures) -> float:
        return -float(m.queue) ** 2

The env computes every agent's reward with `agent_rewards` and then `shape`s them (the pending
penalty, the scale and the neighbours' share).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np


@dataclass(frozen=True)
class StepMeasures:
    delay: float  # D_t: accumulated waiting seconds of vehicles on incoming lanes, at the decision
    prev_delay: float  # D_{t-1}
    queue: int  # halting vehicles on incoming lanes at the decision
    wait_added: float  # waiting seconds added during the step (sum over its seconds of the queue)
    pressure: float  # vehicles on incoming minus vehicles on outgoing lanes of the junction


RewardFn = Callable[[StepMeasures], float]
REWARDS: dict[str, RewardFn] = {}


def register_reward(name: str) -> Callable[[RewardFn], RewardFn]:
    """Decorator: make `env.reward = name` use this function."""
    def add(fn: RewardFn) -> RewardFn:
        if name in REWARDS:
            raise ValueError(f"reward {name!r} is already registered")
        REWARDS[name] = fn
        return fn
    return add


@register_reward("delay_drop")
def delay_drop(m: StepMeasures) -> float:
    return m.prev_delay - m.delay


@register_reward("queue")
def queue(m: StepMeasures) -> float:
    return -float(m.queue)


@register_reward("wait_added")
def wait_added(m: StepMeasures) -> float:
    return -m.wait_added


@register_reward("pressure")
def pressure(m: StepMeasures) -> float:
    return -abs(m.pressure)


def reward(kind: str, m: StepMeasures) -> float:
    try:
        fn = REWARDS[kind]
    except KeyError:
        raise ValueError(f"unknown reward {kind!r}; expected one of {', '.join(REWARDS)}") from None
    return fn(m)


def agent_rewards(kind: str, delay: np.ndarray, prev_delay: np.ndarray, queue: np.ndarray, wait_added: np.ndarray,
                  pressure: np.ndarray) -> np.ndarray:
    """Each agent's reward `kind` from its measures of the step (arrays over the agents, as StepMeasures)."""
    return np.array([reward(kind, StepMeasures(float(delay[k]), float(prev_delay[k]), int(queue[k]),
                                               float(wait_added[k]), float(pressure[k])))
                     for k in range(len(delay))])


def shape(r: np.ndarray, pending: np.ndarray, neighbours: Sequence[Sequence[int]], pending_weight: float = 0.0,
          scale: float = 1.0, neighbour_weight: float = 0.0) -> np.ndarray:
    """The rewards the agents are given, from their rewards `r` (env.pending_weight, reward_scale,
    neighbour_reward_weight): minus pending_weight per vehicle that cannot enter the network and would
    reach the agent first (`pending`), scaled, then plus neighbour_weight times the sum of the scaled
    rewards of its neighbours (the agents one road away) when there is more than one agent."""
    if pending_weight:
        r = r - pending_weight * pending
    r = r * scale
    if neighbour_weight and len(r) > 1:
        r = r + neighbour_weight * np.array([sum(r[j] for j in ns) for ns in neighbours])
    return r
