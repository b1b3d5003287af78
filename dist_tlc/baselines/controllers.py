"""Baseline signal controllers behind one small protocol, and a registry that builds them from specs.

A controller is driven by the same loop as a learned policy: `reset(env)` after `env.reset`, then
`act(obs, info)` before each `env.step`. A controller whose `program` is "actuated" or "network"
lets SUMO run a signal program (an actuated one built over the network's greens, or the one in the
network file), and the env is stepped with `None`.

Specs are strings, so a command line or a config can name any controller: "fixed-time",
"fixed-time:20" (green seconds), "actuated", "network-program", "max-pressure", "max-pressure:0+2" (only
those greens), "random", "random:7" (seed),
"checkpoint:PATH". Code that brings a new kind (the trainer's checkpoints) plugs it in with
`register_controller(prefix, factory)` instead of editing this file.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

from ..config import Config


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


# ------------------------------------------------------------------------------ registry
Factory = Callable[[str, Config], Controller]  # (argument after "prefix:", or "", config) -> controller


@dataclass(frozen=True)
class _Entry:
    factory: Factory
    usage: str  # how the spec is written, for error messages and --help
    placeholder: bool  # only explains that the real factory is not there yet


_REGISTRY: dict[str, _Entry] = {}


def register_controller(prefix: str, factory: Factory, *, usage: str = "", replace: bool = False,
                        placeholder: bool = False) -> None:
    """Make `make_controller("prefix" or "prefix:ARG", cfg)` call `factory(ARG, cfg)`.

    A placeholder (such as "checkpoint" until the trainer registers it) may be replaced freely;
    replacing a real factory needs replace=True, so two plug-ins cannot silently shadow each other.
    """
    if not prefix or ":" in prefix:
        raise ValueError(f"controller prefix must be non-empty and without ':', got {prefix!r}")
    old = _REGISTRY.get(prefix)
    if old is not None and not old.placeholder and not replace:
        raise ValueError(f"controller {prefix!r} is already registered (pass replace=True to override)")
    _REGISTRY[prefix] = _Entry(factory, usage or (old.usage if old else prefix), placeholder)


def registered_controllers() -> list[str]:
    """Spec forms of every registered controller, e.g. 'fixed-time[:GREEN_SECONDS]'."""
    return [_REGISTRY[p].usage for p in sorted(_REGISTRY)]


def make_controller(spec: str, cfg: Config) -> Controller:
    """Build the controller a spec names; unknown specs raise ValueError listing the valid ones."""
    prefix, _, arg = spec.strip().partition(":")
    entry = _REGISTRY.get(prefix)
    if entry is None:
        raise ValueError(f"unknown controller {spec!r}; expected one of {', '.join(registered_controllers())}")
    return entry.factory(arg.strip(), cfg)


def _number(spec: str, arg: str, kind: type) -> Any:
    try:
        return kind(arg)
    except ValueError:
        raise ValueError(f"controller {spec!r}: {arg!r} is not a{'n integer' if kind is int else ' number'}") from None


def _no_arg(name: str, make: Callable[[], Controller]) -> Factory:
    def factory(arg: str, cfg: Config) -> Controller:
        if arg:
            raise ValueError(f"controller {name!r} takes no argument, got {name}:{arg}")
        return make()
    return factory


def _checkpoint_placeholder(arg: str, cfg: Config) -> Controller:
    """Trained policies live in dist_tlc.policy (torch); importing it registers the real factory."""
    from .. import policy  # noqa: F401  (registers "checkpoint" on import)
    if _REGISTRY["checkpoint"].factory is _checkpoint_placeholder:  # pragma: no cover - import did not register
        raise NotImplementedError("controller 'checkpoint:...': dist_tlc.policy did not register it")
    return _REGISTRY["checkpoint"].factory(arg, cfg)


register_controller("fixed-time", lambda arg, cfg: FixedTime(_number("fixed-time:" + arg, arg, float) if arg else 30.0),
                    usage="fixed-time[:GREEN_SECONDS]")
register_controller("actuated", _no_arg("actuated", Actuated))
register_controller("network-program", _no_arg("network-program", NetworkProgram))
def _max_pressure(arg: str, cfg: Config) -> Controller:
    if not arg:
        return MaxPressure()
    return MaxPressure(tuple(_number("max-pressure:" + arg, g, int) for g in arg.split("+")))


register_controller("max-pressure", _max_pressure, usage="max-pressure[:G+G+...]")
register_controller("random", lambda arg, cfg: Random(_number("random:" + arg, arg, int) if arg else cfg.train.seed),
                    usage="random[:SEED]")
register_controller("checkpoint", _checkpoint_placeholder, usage="checkpoint:PATH", placeholder=True)
