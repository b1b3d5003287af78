"""One run = one directory: resolved config, log, events, metrics.csv, eval.csv, checkpoints.

A folder holds one run: `run.json` records its id (created exclusively: a second run cannot
claim the folder), and a fresh run refuses a folder that holds another (`claim`). Every file
that must never be read half-written (checkpoints, latest.json, best.json, run.json, a rolled-back
CSV) goes through atomic.atomic_write. Loading falls back to the previous checkpoint when the
newest is truncated or corrupt; on --resume the CSV rows written after the checkpoint are moved
to a side file (`roll_back_tables`), so a resumed run neither repeats rows nor loses any.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import logging
import os
import time
import tomllib
from pathlib import Path
from typing import Any, Callable, Iterator

from .atomic import TMP_SUFFIX, atomic_write, read_json, write_json
from .config import Config, changed_keys, from_dict, load_config, resumable
from .events import EVENTS_FILE, append_event, read_events
from .host import code_version, read_csv

LOG = logging.getLogger("dist_tlc")
KEEP_CHECKPOINTS = 3
BEST = "best.pt"  # the evaluated parameters that scored best (eval_schedule.EvalSchedule.keep_if_best)
RUN_FILE = "run.json"  # {"run_id", "created", "code"}: whose folder this is
TABLES = ("episodes", "metrics", "eval")  # the CSVs the learner appends to (rolled back on --resume)
ROLLED_BACK = "rolled_back"  # <table>.rolled_back.csv: rows a resume took out of <table>.csv
# what a run writes into its folder: any of them there means the folder holds a run
RUN_MARKERS = (RUN_FILE, "config.toml", "log.txt", EVENTS_FILE, "checkpoints", "errors",
               *(f"{t}.csv" for t in TABLES))


class RunDirError(ValueError):
    """The folder cannot be used as asked (it holds another run, or its checkpoints belong to
    another run or config): bad input, one line, exit code 2."""


class CheckpointError(RuntimeError):
    """A checkpoint (or best.pt) could not be written, e.g. a full disk; the earlier ones are intact."""


class RestoreError(RuntimeError):
    """A checkpoint that reads but does not restore (a state_dict that does not fit the model, a
    counter missing): --resume falls back to the previous checkpoint."""


def one_line(e: BaseException, limit: int = 300) -> str:
    """'Type: message' on one line (a state_dict error spans many), cut to `limit` characters."""
    text = " ".join(f"{type(e).__name__}: {e}".split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def new_run_dir(cfg: Config, name: str = "") -> Path:
    stem = name or f"{cfg.train.algo}-{cfg.env.observation}-{time.strftime('%Y%m%d-%H%M%S')}"
    path = Path(cfg.train.runs_dir) / stem
    k = 1
    while path.exists():
        k += 1
        path = Path(cfg.train.runs_dir) / f"{stem}-{k}"
    return path


def run_files_in(path: str | Path) -> list[str]:
    """The files of a run already in `path` (RUN_MARKERS; an empty checkpoints/ does not count)."""
    path = Path(path)
    if not path.is_dir():
        return []
    found = []
    for name in RUN_MARKERS:
        p = path / name
        if p.is_file() or (p.is_dir() and any(p.iterdir())):
            found.append(name + ("/" if p.is_dir() else ""))
    return found


class RunDir:
    def __init__(self, path: str | Path, create: bool = True):
        self.path = Path(path)
        if create:
            (self.path / "checkpoints").mkdir(parents=True, exist_ok=True)
        self._columns: dict[str, list[str]] = {}
        self._rows: dict[str, int] = {}  # table -> rows in its CSV (counted once, then kept up to date)
        self.sinks: list[Any] = []  # also receive every appended row (tensorboard.py)

    @classmethod
    def claim(cls, path: str | Path, run_id: str) -> "RunDir":
        """A fresh run's folder: refused (RunDirError) if it holds another run's files; otherwise
        created, and run.json written exclusively, so that of two runs started into one folder at
        once only one gets it. An empty or missing folder is fine, and so are files of no run
        (a soak's report folder, a README)."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise RunDirError(f"--run-dir {path} is a file, not a folder")
        found = run_files_in(path)
        if found:
            raise RunDirError(f"--run-dir {path} already holds a run ({', '.join(found[:4])}); writing another "
                              f"into it would destroy its checkpoints: continue it with --resume {path}, "
                              "or give a new or empty folder")
        rd = cls(path)
        try:
            write_json(rd.path / RUN_FILE, {"run_id": run_id, "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                            "code": code_version()}, exclusive=True)
        except FileExistsError:
            raise RunDirError(f"--run-dir {path}: another run claimed this folder just now; give a new folder") from None
        return rd

    def run_id(self) -> str | None:
        """The id of the run this folder holds: run.json's, or, for a folder from before run.json,
        the first `start` event's; None if neither says."""
        try:
            rid = read_json(self.path / RUN_FILE).get("run_id")
            if rid:
                return str(rid)
        except (OSError, ValueError, AttributeError):
            pass
        starts = read_events(self.path, ["start"])
        return str(starts[0]["run_id"]) if starts and starts[0].get("run_id") else None

    def record_run_id(self, run_id: str) -> None:
        """run.json for a folder that has none yet (a RunDir made without claim, an older run)."""
        if not (self.path / RUN_FILE).is_file():
            write_json(self.path / RUN_FILE, {"run_id": run_id, "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
                                              "code": code_version()})

    # ------------------------------------------------------------- config and log
    def write_config(self, cfg: Config) -> None:
        atomic_write(self.path / "config.toml", cfg.to_toml())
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
        rows = self.row_count(table)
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
        self._rows[table] = rows + 1
        for sink in list(self.sinks):
            try:
                sink.write(table, row)
            except Exception as e:  # noqa: BLE001 - a broken sink must not stop training; the CSVs are the record
                self.sinks.remove(sink)
                self.log(f"stopped writing to {type(sink).__name__}: {type(e).__name__}: {e} (the CSVs go on)")

    def row_count(self, table: str) -> int:
        """Rows (below the header) in <table>.csv: counted from the file once, then kept by append_row."""
        if table not in self._rows:
            self._rows[table] = max(0, len(_read_rows(self.path / f"{table}.csv")) - 1)
        return self._rows[table]

    def row_counts(self) -> dict[str, int]:
        """Every table's row count, for a checkpoint: what --resume rolls the CSVs back to."""
        return {t: self.row_count(t) for t in TABLES}

    def roll_back_tables(self, counts: dict[str, int], checkpoint: str) -> dict[str, int]:
        """Keep the first counts[table] rows of each CSV, the rows of the checkpoint a run resumes
        from; the rows after them (written after that checkpoint by the learner that died) move to
        <table>.rolled_back.csv with when, from which checkpoint and at which row (1 = the first
        below the header) they were, so nothing is lost and the resumed run does not repeat them
        (tools/soak.py puts them back in order to measure what a kill cost). The side file is written and fsynced before the CSV is
        replaced (atomically): a crash in between leaves a row twice, never nowhere. Returns
        {table: rows moved}."""
        moved = {}
        for table, keep in counts.items():
            path = self.path / f"{table}.csv"
            rows = _read_rows(path)
            if len(rows) <= int(keep) + 1:
                self._rows[table] = max(0, len(rows) - 1)
                continue
            header, kept, dropped = rows[0], rows[1:int(keep) + 1], rows[int(keep) + 1:]
            side = self.path / f"{table}.{ROLLED_BACK}.csv"
            new = not side.is_file() or not side.stat().st_size
            stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
            with open(side, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["rolled_back_at", "resumed_from", "row", *header])
                w.writerows([stamp, checkpoint, int(keep) + 1 + i, *r] for i, r in enumerate(dropped))
                f.flush()
                os.fsync(f.fileno())
            text = io.StringIO(newline="")
            csv.writer(text).writerows([header, *kept])
            atomic_write(path, text.getvalue())
            self._columns.pop(table, None)
            self._rows[table] = len(kept)
            moved[table] = len(dropped)
            self.log(f"{table}.csv: {len(dropped)} rows written after {checkpoint} moved to {side.name} "
                     "(the resumed run writes its own)", echo=False)
        return moved

    def close_sinks(self) -> None:
        for sink in self.sinks:
            sink.close()
        self.sinks.clear()

    def read_rows(self, table: str) -> list[dict[str, str]]:
        return read_csv(self.path / f"{table}.csv")

    # ------------------------------------------------------------- checkpoints
    def save_checkpoint(self, state: dict[str, Any], updates: int) -> Path:
        """ckpt_<updates>.pt, then latest.json, then the old ones pruned: only checkpoints older than
        this one, keeping KEEP_CHECKPOINTS in all; a newer-numbered file is never deleted. A write
        that fails (a full disk) raises CheckpointError and leaves every earlier file as it was."""
        folder = self.path / "checkpoints"
        final = folder / f"ckpt_{updates:09d}.pt"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            _atomic_save(state, final)
            write_json(folder / "latest.json", {"path": final.name, "updates": updates}, indent=None)
        except OSError as e:
            raise CheckpointError(self._cannot_write(final, e)) from e
        older = [p for p in self.checkpoints() if p.name < final.name]
        for old in older[:max(0, len(older) - (KEEP_CHECKPOINTS - 1))]:
            old.unlink(missing_ok=True)
        return final

    def _cannot_write(self, final: Path, e: OSError) -> str:
        full = " (disk full)" if e.errno in (errno.ENOSPC, errno.EDQUOT) else ""
        kept = [p.name for p in self.checkpoints()]
        return (f"cannot write {final}{full}: {e.strerror or e}; nothing half-written was left, and the earlier "
                f"checkpoints are intact ({', '.join(kept[-KEEP_CHECKPOINTS:]) or 'none yet'})")

    def save_best(self, state: dict[str, Any]) -> Path:
        """checkpoints/best.pt (atomic, like every checkpoint) and best.json, its record for people
        and for a resumed learner; never among checkpoints(), so --resume never starts from it."""
        folder = self.path / "checkpoints"
        final = folder / BEST
        try:
            folder.mkdir(parents=True, exist_ok=True)
            _atomic_save(state, final)
            write_json(folder / "best.json", state["best"])
        except OSError as e:
            raise CheckpointError(self._cannot_write(final, e)) from e
        return final

    def read_best(self) -> dict[str, Any]:
        """best.json; if it is missing or torn (a crash between best.pt and its record, a bad disk),
        the record best.pt itself carries, so a worse epoch never replaces best.pt for want of a
        readable best.json. {} only when there is no readable best.pt either (nothing to protect)."""
        folder = self.path / "checkpoints"
        try:
            best = read_json(folder / "best.json")
            if isinstance(best, dict) and "value" in best:
                return best
        except (OSError, ValueError):
            pass
        if not (folder / BEST).is_file():
            return {}
        try:
            import torch
            best = torch.load(folder / BEST, map_location="cpu", weights_only=True, mmap=True).get("best", {})
        except Exception as e:  # noqa: BLE001 - an unreadable best.pt holds nothing worth keeping
            self.log(f"best.json and {BEST} are both unreadable ({one_line(e)}); the next evaluation sets best.pt")
            return {}
        self.log(f"best.json is missing or unreadable; took the best score from {BEST} itself "
                 f"({best.get('metric')} {best.get('value')} at epoch {best.get('epoch')})", echo=False)
        return dict(best)

    def checkpoints(self) -> list[Path]:
        folder = self.path / "checkpoints"
        return sorted(folder.glob("ckpt_*.pt")) if folder.is_dir() else []

    def readable_checkpoints(self, check: Callable[[dict[str, Any], Path], None] | None = None
                             ) -> Iterator[tuple[dict[str, Any], Path]]:
        """(state, path) of each checkpoint that loads, newest first; an unreadable one (truncated,
        corrupt) is skipped with a log line. `check(state, path)` may refuse one by raising
        (RunDirError): that ends the iteration with the error, it is not a fallback."""
        for path in reversed(self.checkpoints()):
            try:
                state = load_checkpoint(path)
            except Exception as e:  # noqa: BLE001 - any unreadable file means: try the previous one
                self.log(f"checkpoint {path.name} is unreadable ({one_line(e)}); trying the previous one")
                continue
            if check is not None:
                check(state, path)
            yield state, path

    def load_latest_checkpoint(self) -> tuple[dict[str, Any], Path] | None:
        """The newest checkpoint that loads; corrupt or truncated ones are skipped with a log line."""
        return next(self.readable_checkpoints(), None)

    def remove_stale_temporaries(self) -> list[str]:
        """*.tmp in checkpoints/ and the run folder: writes a killed learner never finished
        (atomic_write renames only a whole file). They hold nothing the finished files lack."""
        gone = []
        for folder in (self.path, self.path / "checkpoints"):
            for tmp in sorted(folder.glob(f"*{TMP_SUFFIX}")) if folder.is_dir() else []:
                tmp.unlink(missing_ok=True)
                gone.append(tmp.name)
        if gone:
            self.log(f"removed {', '.join(gone)}: left by a write that did not finish (a killed learner)", echo=False)
        return gone

    def check_checkpoint_belongs(self, state: dict[str, Any], path: Path, run_id: str | None,
                                 config_text: str) -> None:
        """RunDirError unless the checkpoint is this folder's run's: its run id is the folder's
        (`run_id`, when the folder records one) and its config differs from the folder's
        config.toml (`config_text`) only in keys a resume may change (config.RESUMABLE)."""
        where = f"--resume {self.path}: {path.name}"
        if run_id and state.get("run_id") != run_id:
            raise RunDirError(f"{where} belongs to run {state.get('run_id')}, but the folder holds run {run_id} "
                              "(two runs were written into one folder); refusing to continue one run from the "
                              "other's checkpoint: start a new run, or copy one run's files into a folder of its own")
        if "config" not in state:
            return
        theirs, ours = (from_dict(tomllib.loads(t), source=s) for t, s in
                        ((state["config"], str(path)), (config_text, str(self.path / "config.toml"))))
        differ = [k for k in changed_keys(theirs, ours) if not resumable(k)]
        if differ:
            shown = ", ".join(f"{k} ({theirs.value(k)!r} in the checkpoint, {ours.value(k)!r} in config.toml)"
                              for k in differ[:3])
            raise RunDirError(f"{where} was written under another config than {self.path / 'config.toml'}: {shown}"
                              f"{' ...' if len(differ) > 3 else ''}; refusing to resume it under a config it was "
                              "not trained with: start a new run")


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    # weights_only: a checkpoint is data, never code
    import torch  # here, not at the top: `train`'s bad-input errors come before torch is loaded
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or "model" not in state or "counters" not in state:
        raise ValueError(f"{path} is not a dist_tlc checkpoint (no model/counters)")
    return state


def _atomic_save(state: dict[str, Any], final: Path) -> Path:
    # atomic: a reader sees the old or the new file, never half of one; a failed write leaves no .tmp
    import torch
    return atomic_write(final, lambda f: torch.save(state, f))


def _read_rows(path: Path) -> list[list[str]]:
    """Every row of a CSV, header first; [] when there is no file."""
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.reader(f))


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, dict)):  # per-signal figures, green shares: JSON a reader can parse back
        return json.dumps(v, separators=(",", ":"))
    return v
