"""The environment: the only package that imports libsumo (imported lazily, on first use)."""
from __future__ import annotations

from typing import Any

__all__ = ["SignalEnv", "make_env", "SimulationError"]


from .errors import SimulationError  # noqa: E402  (no libsumo)


def __getattr__(name: str) -> Any:
    if name in ("SignalEnv", "make_env"):
        from . import signal_env
        return getattr(signal_env, name)
    raise AttributeError(name)
