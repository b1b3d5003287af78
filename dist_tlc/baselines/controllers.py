"""Baseline signal controllers behind one small protocol.

A controller is driven by the same loop as a learned policy (`episodes.run_episodes`):
`reset(env)` after `env.reset`, then `act(obs, info)` before each `env.step`. A controller whose
`program` is "actuated" or "network" lets SUMO run a signal program (an actuated one built over
the network's greens, or the one in the network file), and the env is stepped with `None`.
The spec strings that name them ("fixed-time:20", "max-pressure:0+2", ...) are registered in
`dist_tlc.episodes`, beside the trained policies' "checkpoint:PATH".
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    name: str
    program: str  # "agent": act() picks the green; "actuated" / "network": a SUMO program drives it

    def reset(self, env: Any) -> None:
        """Called after env.reset(); may read env.n_actions, env.cfg.delta_t, env.greens."""

    def act(self, obs: np.ndarray, info: dict) -> int | None:
        """The green phase index to request for the next decision step (None when SUMO drives)."""


class FixedTime:
    """Pre-timed control with an equal split: every green phase in program order for green_seconds.

    green_seconds is rounded to whole decision steps. The env inserts the yellow inside the first
    step of each new green, so one cycle lasts n_greens * steps * delta_t seconds, yellows included.
    """

    program = "agent"

    def __init__(self, green_seconds: float = 30.0):
        if green_seconds <= 0:
            raise ValueError(f"fixed-time green_seconds must be > 0, got {green_seconds}")
        self.green_seconds = float(green_seconds)
        self.name = "fixed-time" if self.green_seconds == 30.0 else f"fixed-time:{self.green_seconds:g}"

    def reset(self, env: Any) -> None:
        self.n_actions = env.n_actions
        self.steps_per_green = max(1, int(round(self.green_seconds / env.cfg.delta_t)))
        self.target = 0  # the env starts every episode on green 0
        self.held = -1  # decision steps the target green has been shown (the reset info counts none)

    def act(self, obs: np.ndarray, info: dict) -> int:
        if info["green"] == self.target:  # the last step showed it (a request held back by min_green does not count)
            self.held += 1
        if self.held >= self.steps_per_green:
            self.target = (self.target + 1) % self.n_actions
            self.held = 0
        return self.target


class _SumoDriven:
    """A controller that leaves the signal to a SUMO program (`program`): the env is stepped with None."""

    name = ""
    program = ""

    def reset(self, env: Any) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict) -> None:
        return None


class Actuated(_SumoDriven):
    """SUMO's gap-based actuated controller over the network's green phases (the env builds it)."""

    name = "actuated"
    program = "actuated"


class NetworkProgram(_SumoDriven):
    """The signal program the network file ships with, run by SUMO as it is: the plan a junction
    has today (netconvert writes a fixed-time plan: e.g. 33 s through greens and 6 s protected
    lefts), against which a user's own network is usually judged."""

    name = "network-program"
    program = "network"


class MaxPressure:
    """Greedy max-pressure (Varaiya 2013): the green whose links have the largest in-out imbalance.

    greens: only these green phases (indices in program order) are ever chosen, e.g. (0, 2) for the
    two through phases of a junction with protected lefts ("max-pressure:0+2")."""

    program = "agent"

    def __init__(self, greens: tuple[int, ...] | None = None):
        self.greens = None if greens is None else tuple(sorted(set(greens)))
        self.name = "max-pressure" if self.greens is None else "max-pressure:" + "+".join(map(str, self.greens))
        if self.greens is not None and len(self.greens) < 2:
            raise ValueError(f"controller {self.name!r}: name at least two green phases")
        self._excluded: np.ndarray | None = None  # per green: True where it may not be chosen

    def reset(self, env: Any) -> None:
        if self.greens is None:
            return
        if self.greens[0] < 0 or self.greens[-1] >= env.n_actions:
            raise ValueError(f"controller {self.name!r}: the junction has green phases 0..{env.n_actions - 1}")
        self._excluded = np.full(env.n_actions, True)
        self._excluded[list(self.greens)] = False

    def act(self, obs: np.ndarray, info: dict) -> int:
        pressures = np.asarray(info["action_pressures"], np.float64)
        if self._excluded is not None:
            pressures = np.where(self._excluded, -np.inf, pressures)
        current = int(info["green"])
        if pressures[current] >= pressures.max():  # ties keep the current green: no needless yellow
            return current
        return int(np.argmax(pressures))


class Random:
    """A uniformly random green each decision, from its own generator (a lower bound)."""

    program = "agent"

    def __init__(self, seed: int = 0):
        self.seed = int(seed)
        self.name = "random"
        self.rng = np.random.default_rng(self.seed)

    def reset(self, env: Any) -> None:
        self.n_actions = env.n_actions

    def act(self, obs: np.ndarray, info: dict) -> int:
        return int(self.rng.integers(self.n_actions))
