"""The environment: the only package that imports libsumo (imported lazily, on first use)."""
from __future__ import annotations

from typing import Any

__all__ = ["SignalEnv", "make_env", "SimulationError"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import signal_env
        return getattr(signal_env, name)
    raise AttributeError(name)
