"""TensorBoard scalars of a run: the same numbers as its CSVs, as curves.

The CSVs (metrics.csv, eval.csv, episodes.csv) stay the record; `TensorBoardSink` writes
RUN_DIR/tensorboard/ beside them, live during training (`train.tensorboard`, on by default when the
package is installed), and `dist-tlc tensorboard RUN_DIR` writes it afterwards from the CSVs
(tools/tensorboard.py, through the same sink), so a run trained without it can still be looked at:

    tensorboard --logdir RUN_DIR/tensorboard        (or the parent of several runs)

Every number is plotted against environment decisions (`train/steps`), the x-axis the learning
curves in the report use too. Needs the optional `tensorboard` package (pip install tensorboard),
imported only when a sink is made.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

FOLDER = "tensorboard"
# per-episode columns worth a curve (the rest of an episodes.csv row is bookkeeping)
EPISODE_SCALARS = ("mean_reward", "mean_waiting_time", "mean_queue", "mean_delay", "mean_time_loss",
                   "vehicles_finished", "vehicles_pending", "teleports")
EVAL_SCALARS = ("mean_waiting_time", "mean_queue", "mean_delay", "mean_reward", "throughput_per_hour",
                "vehicles_unfinished", "teleports")


class TensorBoardMissing(RuntimeError):
    pass


def _summary_writer(logdir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as e:  # torch raises ImportError naming tensorboard when the package is absent
        raise TensorBoardMissing("train.tensorboard = true needs the tensorboard package: pip install tensorboard "
                                 f"(or set train.tensorboard = false; the CSVs are written either way) [{e}]") from None
    return SummaryWriter(log_dir=str(logdir), flush_secs=10)


def _number(value: Any) -> float | None:
    if value is None or value == "" or isinstance(value, bool):
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def scalars(table: str, row: dict[str, Any]) -> tuple[int | None, dict[str, float]]:
    """(x, {tag: value}) for one CSV row of `table`: what TensorBoard plots for it."""
    if table == "metrics":
        step = _number(row.get("train/steps"))
        out = {k: v for k, v in ((k, _number(v)) for k, v in row.items() if "/" in k and k != "train/steps")
               if v is not None}
        out.update({"perf/wall_minutes": v / 60.0} if (v := _number(row.get("time_s"))) is not None else {})
    elif table == "episodes":
        step = _number(row.get("steps"))
        out = {f"episode/{k}": v for k in EPISODE_SCALARS if (v := _number(row.get(k))) is not None}
    elif table == "eval":
        step = _number(row.get("train_steps"))
        who = str(row.get("controller") or "policy")
        out = {f"eval_episodes/{who}/{k}": v for k in EVAL_SCALARS if (v := _number(row.get(k))) is not None}
    else:
        return None, {}
    return (None if step is None else int(step)), out


class TensorBoardSink:
    """Receives every row the run appends to its CSVs (RunDir.append_row) and writes its scalars."""

    def __init__(self, run_dir: str | Path):
        self.logdir = Path(run_dir) / FOLDER
        self.writer = _summary_writer(self.logdir)

    def write(self, table: str, row: dict[str, Any]) -> None:
        step, values = scalars(table, row)
        if step is None:
            return
        for tag, v in values.items():
            self.writer.add_scalar(tag, v, global_step=step)

    def write_text(self, tag: str, text: str) -> None:
        self.writer.add_text(tag, text)

    def close(self) -> None:
        self.writer.flush()
        self.writer.close()
