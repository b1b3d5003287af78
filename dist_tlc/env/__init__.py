"""The environment: the only package that imports libsumo (imported lazily, on first use).

`NetworkEnv` (network_env.py) runs every controlled signal of a network as an agent;
`SignalEnv` (signal_env.py) is its one-agent view for single-signal scenarios and the trainer.
"""
from __future__ import annotations

from typing import Any

from .errors import SimulationError  # no libsumo

__all__ = ["SignalEnv", "make_signal_env", "make_env", "NetworkEnv", "make_network_env", "SimulationError"]
_LAZY = {"SignalEnv": "signal_env", "make_signal_env": "signal_env", "make_env": "signal_env",  # make_env: the old name
         "NetworkEnv": "network_env", "make_network_env": "network_env"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(name)
