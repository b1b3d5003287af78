"""A learner's checkpoints: what one holds beyond the learner's counters, and when one is written.

- `Checkpoints`: ckpt_<updates>.pt every `train.checkpoint_every` updates (and when the learner
  asks), with the core's state, every random stream and each CSV's row count (what --resume rolls
  the CSVs back to), and its `checkpoint` event;
- `random_streams` / `set_random_streams`: every random stream the learner draws from (Python's,
  numpy's, torch's and the core's own), so that a resumed run draws what the run would have drawn;
- `emergency_checkpoint`: after an error ended the training loop, write one only if the state is
  consistent (the error was not a checkpoint write, every parameter is finite).
"""
from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import torch

from .algos.core import LearnerCore
from .books import Books, Clock
from .rundir import CheckpointError, RunDir, one_line


def rng_states(core: LearnerCore) -> dict[str, str]:
    """Every random stream the learner draws from, as JSON text (a weights_only checkpoint holds
    strings, not numpy arrays or pickled objects). torch's state is stored beside it as a tensor."""
    py = random.getstate()
    name, keys, pos, has_gauss, cached = np.random.get_state()
    return {"python": json.dumps([py[0], list(py[1]), py[2]]),
            "numpy": json.dumps([name, keys.tolist(), int(pos), int(has_gauss), float(cached)]),
            **core.rng_states()}


def set_rng_states(states: dict[str, str], core: LearnerCore) -> None:
    if "python" in states:
        v, internal, gauss = json.loads(states["python"])
        random.setstate((v, tuple(internal), gauss))
    if "numpy" in states:
        name, keys, pos, has_gauss, cached = json.loads(states["numpy"])
        np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
    core.set_rng_states(states)


def random_streams(core: LearnerCore) -> dict[str, Any]:
    """A checkpoint's "torch_rng" (a tensor) and "rng" (the others, rng_states)."""
    return {"torch_rng": torch.get_rng_state(), "rng": rng_states(core)}


def set_random_streams(state: dict[str, Any], core: LearnerCore) -> None:
    """Each stream a checkpoint holds, set (an older checkpoint may hold none)."""
    if "torch_rng" in state:
        torch.set_rng_state(state["torch_rng"])
    if "rng" in state:
        set_rng_states(state["rng"], core)


def emergency_checkpoint(e: BaseException, parameters: Iterable[torch.Tensor],
                         write: Callable[[str], Path]) -> tuple[str | None, str]:
    """After error `e`: (the checkpoint `write(reason)` wrote, or None; why none was). None when the
    error came from a checkpoint write (CheckpointError: the disk, not the state, is the problem), a
    parameter is not finite, or the write failed too."""
    if isinstance(e, CheckpointError):
        return None, "the error was a checkpoint write"
    if not all(bool(torch.isfinite(p).all()) for p in parameters):
        return None, "the parameters are not finite"
    try:
        return write(one_line(e)).name, ""
    except Exception as e2:  # noqa: BLE001 - the original error is what goes on up
        return None, f"it could not be written ({one_line(e2)})"


class Checkpoints:
    def __init__(self, rundir: RunDir, books: Books, clock: Clock, core: LearnerCore, every: int):
        self.rundir, self.books, self.clock, self.core, self.every = rundir, books, clock, core, every
        self.last_updates = core.updates  # the updates of the last checkpoint written

    def due(self) -> bool:
        return self.core.updates - self.last_updates >= self.every

    def save(self, counters: dict[str, Any], run: dict[str, Any], steps: int, emergency: str = "") -> Path:
        """One checkpoint: the core's state, the learner's `counters` and `run` (its id, config and
        evaluation history), every random stream and each CSV's row count; emergency: the error it
        was written after, kept in it and its event. A failed write raises CheckpointError."""
        state = {**self.core.state_dict(), "counters": counters, **run, **random_streams(self.core),
                 "tables": self.rundir.row_counts()}
        if emergency:
            state["emergency"] = emergency
        path = self.rundir.save_checkpoint(state, self.core.updates)
        self.books.event("checkpoint", updates=self.core.updates, steps=steps, file=path.name,
                         time_s=round(self.clock.elapsed, 2), **({"emergency": emergency} if emergency else {}))
        self.last_updates = self.core.updates
        return path
