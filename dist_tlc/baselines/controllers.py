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
    program: str  # "agent": act() picks the greens; "actuated" / "network": SUMO programs drive them

    def reset(self, env: Any) -> None:
        """Called after env.reset(); may read env.n_actions, env.action_mask, env.cfg.delta_t."""

    def act(self, obs: np.ndarray, info: dict) -> Any:
        """The green phase index to request for the next decision step, one per signal: an int
        array (K,) for a NetworkEnv's batched info, an int for a one-signal info (scalar
        info["green"]); None when SUMO drives."""


def greens_per_signal(env: Any) -> np.ndarray:
    """How many greens each controlled signal has (its action mask's width), (K,)."""
    mask = getattr(env, "action_mask", None)
    return np.asarray(mask).sum(axis=1) if mask is not None else np.array([env.n_actions])


def _batched(info: dict, key: str) -> tuple[np.ndarray, bool]:
    """info[key] with an agent axis, and whether it had none (a one-signal info)."""
    value = np.asarray(info[key])
    single = value.ndim == (0 if key == "green" else 1)
    return (value[None] if single else value), single


def _answer(actions: np.ndarray, single: bool) -> Any:
    return int(actions[0]) if single else actions


class FixedTime:
    """Pre-timed control with an equal split: every green phase in program order for green_seconds,
    at every signal (all start on green 0 at the reset).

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
        self.n_greens = greens_per_signal(env)
        self.steps_per_green = max(1, int(round(self.green_seconds / env.cfg.delta_t)))
        self.target = np.zeros(len(self.n_greens), np.int64)  # the env starts every episode on green 0
        self.held = np.full(len(self.n_greens), -1)  # decision steps the target has been shown (reset counts none)

    def act(self, obs: np.ndarray, info: dict) -> Any:
        green, single = _batched(info, "green")
        # the last step showed it (a request held back by min_green does not count)
        self.held += green == self.target
        due = self.held >= self.steps_per_green
        self.target = np.where(due, (self.target + 1) % self.n_greens, self.target)
        self.held = np.where(due, 0, self.held)
        return _answer(self.target.copy(), single)


class _SumoDriven:
    """A controller that leaves the signal to a SUMO program (`program`): the env is stepped with None."""

    name = ""
    program = ""

    def reset(self, env: Any) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict) -> None:
        return None


class Actuated(_SumoDriven):
    """SUMO's gap-based actuated controller over each signal's green phases (the env builds it)."""

    name = "actuated"
    program = "actuated"


class NetworkProgram(_SumoDriven):
    """The signal programs the network file ships with, run by SUMO as they are: the plan a junction
    has today (netconvert writes a fixed-time plan: e.g. 33 s through greens and 6 s protected
    lefts), against which a user's own network is usually judged."""

    name = "network-program"
    program = "network"


class MaxPressure:
    """Greedy max-pressure (Varaiya 2013) at every signal: the green whose movements have the largest
    in-out imbalance (the env's movement-based `action_pressures`, -inf on padded actions).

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
        fewest = int(greens_per_signal(env).min())
        if self.greens[0] < 0 or self.greens[-1] >= fewest:
            raise ValueError(f"controller {self.name!r}: a controlled signal has green phases 0..{fewest - 1}")
        self._excluded = np.full(env.n_actions, True)
        self._excluded[list(self.greens)] = False

    def act(self, obs: np.ndarray, info: dict) -> Any:
        pressures, single = _batched(info, "action_pressures")
        pressures = pressures.astype(np.float64)
        green = np.atleast_1d(np.asarray(info["green"]))
        if self._excluded is not None:
            pressures = np.where(self._excluded[: pressures.shape[1]], -np.inf, pressures)
        best = np.argmax(pressures, axis=1)
        # ties keep the current green: no needless yellow
        keep = pressures[np.arange(len(green)), green] >= pressures.max(axis=1)
        return _answer(np.where(keep, green, best), single)


class Random:
    """A uniformly random green at each signal each decision, from its own generator (a lower bound)."""

    program = "agent"

    def __init__(self, seed: int = 0):
        self.seed = int(seed)
        self.name = "random"
        self.rng = np.random.default_rng(self.seed)

    def reset(self, env: Any) -> None:
        self.n_greens = greens_per_signal(env)

    def act(self, obs: np.ndarray, info: dict) -> Any:
        single = np.asarray(info.get("green", 0)).ndim == 0
        if single:
            return int(self.rng.integers(self.n_greens[0]))
        return np.array([self.rng.integers(n) for n in self.n_greens], np.int64)
