"""Gymnasium's `Box` and `Discrete`: the spaces the env and the observations declare.

gymnasium is a dependency (pyproject.toml), and `import dist_tlc` imports it (env/gym.py registers
the Gymnasium ids), so Stable-Baselines3, CleanRL and PettingZoo users get the real spaces. The
stand-in below (the same fields; the env itself needs only shapes and dtypes) is used only where
gymnasium cannot be imported, and `import dist_tlc` fails there before it gets this far.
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
