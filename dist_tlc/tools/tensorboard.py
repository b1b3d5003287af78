"""`dist-tlc tensorboard RUN_DIR`: a run's TensorBoard scalars written afterwards from its CSVs, for
a run trained without train.tensorboard, through the sink training writes them live with
(dist_tlc/tensorboard.py: the scalars, the folder, the writer)."""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import Iterable

from ..tensorboard import FOLDER, TensorBoardSink, scalars

EXPORTED = "EXPORTED_FROM_CSV"  # marks a folder written by export_run, not live


def export_run(run_dir: str | Path, tables: Iterable[str] = ("metrics", "episodes", "eval")) -> tuple[Path, int]:
    """Write RUN_DIR/tensorboard/ from the run's CSVs; (folder, number of scalars written).

    An earlier export is replaced; a folder the run wrote live (train.tensorboard) is left
    alone (exporting too would draw every curve twice), and that is an error naming it."""
    from ..host import read_csv
    run_dir = Path(run_dir)
    if not (run_dir / "metrics.csv").is_file():
        raise FileNotFoundError(f"{run_dir} is not a run directory (no metrics.csv)")
    logdir = run_dir / FOLDER
    marker = logdir / EXPORTED
    if logdir.is_dir() and any(logdir.iterdir()):
        if not marker.is_file():
            raise FileExistsError(f"{logdir} was written live by the run (train.tensorboard); "
                                  f"it is already complete: tensorboard --logdir {logdir}")
        shutil.rmtree(logdir)
    sink = TensorBoardSink(run_dir)
    n = 0
    for table in tables:
        path = run_dir / f"{table}.csv"
        for row in (read_csv(path) if path.is_file() else []):
            step, values = scalars(table, row)
            if step is not None:
                for tag, v in values.items():
                    sink.writer.add_scalar(tag, v, global_step=step)
                    n += 1
    config = run_dir / "config.toml"
    if config.is_file():
        sink.write_text("config", "```\n" + config.read_text() + "\n```")
    sink.close()
    marker.write_text(f"exported from {run_dir}'s CSVs by dist-tlc tensorboard; rerun it to refresh\n")
    return logdir, n
