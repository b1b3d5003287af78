"""Algorithms as plug-ins: each is one module that provides an `Algo` entry (core.py), listed here.

    ALGOS["a3c"]   asynchronous advantage actor-critic: actors send gradients (a3c.py)
    ALGOS["apex"]  Ape-X distributed prioritized DQN: actors send transitions (apex.py; maths in dqn.py)

`train.algo` names a key of ALGOS; config validation, the builders in wiring.py and the shells
read everything algorithm-specific from the entry. docs/design.md, "Adding an algorithm".
"""
from __future__ import annotations

from . import a3c, apex
from .core import ActorCore, Algo, LearnerCore

ALGOS: dict[str, Algo] = {"a3c": a3c.ALGO, "apex": apex.ALGO}


def get_algo(name: str) -> Algo:
    try:
        return ALGOS[name]
    except KeyError:
        raise ValueError(f"train.algo = {name!r}; expected one of {sorted(ALGOS)}") from None


__all__ = ["ALGOS", "Algo", "ActorCore", "LearnerCore", "get_algo"]
