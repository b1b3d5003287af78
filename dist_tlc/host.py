"""Facts about this machine, process and checkout, read one way everywhere (stdlib only), and
the process name that ps and top show."""
from __future__ import annotations

import csv
import os
import subprocess
from pathlib import Path
from typing import Any

PACKAGE_ROOT = Path(__file__).resolve().parent.parent  # the checkout (or site-packages) holding dist_tlc


def meminfo_bytes(field: str = "MemAvailable") -> int:
    """A /proc/meminfo field in bytes (MemAvailable, MemTotal, ...); 0 where there is no /proc."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def available_memory() -> int:
    """Memory the kernel can give without swapping (MemAvailable), bytes; 0 if unknown."""
    return meminfo_bytes("MemAvailable")


def proc_status_bytes(field: str, pid: int | str = "self", proc: str = "/proc") -> int | None:
    """A memory field of /proc/PID/status (VmRSS, VmHWM, ...) in bytes; None when the process is
    gone or a zombie (no memory left to count)."""
    try:
        with open(f"{proc}/{pid}/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def git_commit(short: bool = True) -> dict[str, Any]:
    """Which dist_tlc runs: {"commit": abbreviated hash, "dirty": files changed in dist_tlc/ or
    launch/} when it runs from a git checkout, else {}."""
    git = ["git", "-C", str(PACKAGE_ROOT)]
    try:
        head = subprocess.run([*git, "rev-parse", "--short" if short else "--verify", "HEAD"],
                              capture_output=True, text=True, timeout=10)
        if head.returncode != 0 or not head.stdout.strip():
            return {}
        dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no", "--", "dist_tlc", "launch"],
                               capture_output=True, text=True, timeout=10).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"commit": head.stdout.strip(), "dirty": dirty}


def code_version() -> str:
    """The git commit the package runs from, '+changes' when dist_tlc/ or launch/ differ from it,
    or 'unknown' outside a checkout."""
    g = git_commit()
    if not g:
        return "unknown"
    return g["commit"] + ("+changes" if g["dirty"] else "")


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """A CSV file with a header row as dicts; [] when the file is not there (yet)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def name_process(name: str) -> None:
    """Show `name` in ps/top (Linux comm, 15 bytes), so people and tools can tell actors from the
    evaluator (and the benchmark's synthetic actors from both)."""
    try:
        with open("/proc/self/comm", "w") as f:
            f.write(name[:15])
    except OSError:  # not Linux, or /proc read-only: cosmetic only
        pass


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]
