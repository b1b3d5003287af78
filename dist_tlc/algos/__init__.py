"""Algorithms as plug-ins: each is one module that provides an `Algo` entry (core.py) named `ALGO`,
listed here by module so that naming one (config validation) imports no torch.

    ALGOS["a3c"]   asynchronous advantage actor-critic: actors send gradients (a3c.py)
    ALGOS["apex"]  Ape-X distributed prioritized DQN: actors send transitions (apex.py; maths in dqn.py)

`train.algo` names a key of ALGOS; the builders in wiring.py and the shells read everything
algorithm-specific from `get_algo(name)`. docs/design.md, "Adding an algorithm".
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .core import Algo

ALGOS: dict[str, str] = {"a3c": "dist_tlc.algos.a3c", "apex": "dist_tlc.algos.apex"}  # name -> module with ALGO


def get_algo(name: str) -> "Algo":
    try:
        module = ALGOS[name]
    except KeyError:
        raise ValueError(f"train.algo = {name!r}; expected one of {sorted(ALGOS)}") from None
    return importlib.import_module(module).ALGO


__all__ = ["ALGOS", "get_algo"]
