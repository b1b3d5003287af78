"""One run = one directory: resolved config, log, events, metrics.csv, eval.csv, checkpoints.

Checkpoints are written atomically (temporary file, fsync, rename) and the last few are kept;
loading falls back to the previous checkpoint when the newest is truncated or corrupt.
"""
from __future__ import annotations

import csv
import json
import logging
import os
import time
from pathlib import Path
from typing import Any

import torch

from .config import Config, load_config
from .events import append_event
from .host import code_version, read_csv

LOG = logging.getLogger("dist_tlc")
KEEP_CHECKPOINTS = 3
BEST = "best.pt"  # the evaluated parameters that scored best (Learner._keep_if_best)


def new_run_dir(cfg: Config, name: str = "") -> Path:
    stem = name or f"{cfg.train.algo}-{cfg.env.observation}-{time.strftime('%Y%m%d-%H%M%S')}"
    path = Path(cfg.train.runs_dir) / stem
    k = 1
    while path.exists():
        k += 1
        path = Path(cfg.train.runs_dir) / f"{stem}-{k}"
    return path


class RunDir:
    def __init__(self, path: str | Path, create: bool = True):
        self.path = Path(path)
        if create:
            (self.path / "checkpoints").mkdir(parents=True, exist_ok=True)
        self._columns: dict[str, list[str]] = {}
        self.sinks: list[Any] = []  # also receive every appended row (tools/tensorboard.py)

    # ------------------------------------------------------------- config and log
    def write_config(self, cfg: Config) -> None:
        (self.path / "config.toml").write_text(cfg.to_toml())
        self.log(f"code: {code_version()}", echo=False)

    def read_config(self) -> Config:
        return load_config(self.path / "config.toml")

    def event(self, event: str, **fields: Any) -> None:
        """Append one event to events.jsonl (events.py lists the kinds): what tools read."""
        append_event(self.path, event, **fields)

    def log(self, line: str, echo: bool = True) -> None:
        with open(self.path / "log.txt", "a") as f:
            f.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {line}\n")
        if echo:
            print(f"[{time.strftime('%H:%M:%S')}] {line}", flush=True)

    # ------------------------------------------------------------- tables
    def append_row(self, table: str, row: dict[str, Any]) -> None:
        """Append to <table>.csv; the first row fixes the columns (later extra keys are dropped)."""
        path = self.path / f"{table}.csv"
        cols = self._columns.get(table)
        if cols is None:
            if path.exists() and path.stat().st_size:
                with open(path) as f:
                    cols = next(csv.reader(f))
            else:
                cols = list(row)
                with open(path, "w", newline="") as f:
                    csv.writer(f).writerow(cols)
            self._columns[table] = cols
        with open(path, "a", newline="") as f:
            csv.writer(f).writerow([_fmt(row.get(c, "")) for c in cols])
        for sink in list(self.sinks):
            try:
                sink.write(table, row)
            except Exception as e:  # noqa: BLE001 - a broken sink must not stop training; the CSVs are the record
                self.sinks.remove(sink)
                self.log(f"stopped writing to {type(sink).__name__}: {type(e).__name__}: {e} (the CSVs go on)")

    def close_sinks(self) -> None:
        for sink in self.sinks:
            sink.close()
        self.sinks.clear()

    def read_rows(self, table: str) -> list[dict[str, str]]:
        return read_csv(self.path / f"{table}.csv")

    # ------------------------------------------------------------- checkpoints
    def save_checkpoint(self, state: dict[str, Any], updates: int) -> Path:
        (self.path / "checkpoints").mkdir(parents=True, exist_ok=True)
        final = _atomic_save(state, self.path / "checkpoints" / f"ckpt_{updates:09d}.pt")
        for old in self.checkpoints()[:-KEEP_CHECKPOINTS]:
            old.unlink(missing_ok=True)
        (self.path / "checkpoints" / "latest.json").write_text(json.dumps({"path": final.name, "updates": updates}))
        return final

    def save_best(self, state: dict[str, Any]) -> Path:
        """checkpoints/best.pt (atomic, like every checkpoint) and best.json, its record for people
        and for a resumed learner; never among checkpoints(), so --resume never starts from it."""
        (self.path / "checkpoints").mkdir(parents=True, exist_ok=True)
        final = _atomic_save(state, self.path / "checkpoints" / BEST)
        (self.path / "checkpoints" / "best.json").write_text(json.dumps(state["best"], indent=1) + "\n")
        return final

    def read_best(self) -> dict[str, Any]:
        try:
            return json.loads((self.path / "checkpoints" / "best.json").read_text())
        except (OSError, ValueError):
            return {}

    def checkpoints(self) -> list[Path]:
        folder = self.path / "checkpoints"
        return sorted(folder.glob("ckpt_*.pt")) if folder.is_dir() else []

    def load_latest_checkpoint(self) -> tuple[dict[str, Any], Path] | None:
        """The newest checkpoint that loads; corrupt or truncated ones are skipped with a log line."""
        for path in reversed(self.checkpoints()):
            try:
                return load_checkpoint(path), path
            except Exception as e:  # noqa: BLE001 - any unreadable file means: try the previous one
                self.log(f"checkpoint {path.name} is unreadable ({type(e).__name__}: {e}); trying the previous one")
        return None


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    # weights_only: a checkpoint is data, never code
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or "model" not in state or "counters" not in state:
        raise ValueError(f"{path} is not a dist_tlc checkpoint (no model/counters)")
    return state


def _atomic_save(state: dict[str, Any], final: Path) -> Path:
    tmp = final.with_suffix(".pt.tmp")
    with open(tmp, "wb") as f:
        torch.save(state, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, final)  # atomic: a reader sees the old or the new file, never half of one
    return final


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, dict)):  # per-signal figures, green shares: JSON a reader can parse back
        return json.dumps(v, separators=(",", ":"))
    return v
