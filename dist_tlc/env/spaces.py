"""Gymnasium spaces when gymnasium is installed; a minimal stand-in with the same fields otherwise.

gymnasium is not a dependency: our actors need only shapes and dtypes. A user who drives the env
from Stable-Baselines3 or CleanRL has gymnasium installed and gets the real spaces.
"""
from __future__ import annotations

import numpy as np

try:  # pragma: no cover - depends on the user's environment
    from gymnasium.spaces import Box, Discrete  # type: ignore
except ImportError:
    class Box:  # type: ignore[no-redef]
        def __init__(self, low, high, shape, dtype):
            self.low, self.high, self.shape, self.dtype = low, high, tuple(shape), np.dtype(dtype)

        def contains(self, x) -> bool:
            x = np.asarray(x)
            return x.shape == self.shape and bool(np.all(x >= self.low)) and bool(np.all(x <= self.high))

        def __repr__(self) -> str:
            return f"Box({self.low}, {self.high}, {self.shape}, {self.dtype})"

    class Discrete:  # type: ignore[no-redef]
        def __init__(self, n: int):
            self.n, self.shape, self.dtype = int(n), (), np.dtype(np.int64)

        def sample(self, rng: np.random.Generator | None = None) -> int:
            return int((rng or np.random.default_rng()).integers(self.n))

        def contains(self, x) -> bool:
            return 0 <= int(x) < self.n

        def __repr__(self) -> str:
            return f"Discrete({self.n})"
