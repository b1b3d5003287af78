"""SUMO's netconvert, found and run one way for every network this project builds."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path


def netconvert_binary() -> str:
    """netconvert on PATH, beside this Python (a venv's bin/), or inside the eclipse-sumo wheel."""
    found = shutil.which("netconvert") or shutil.which("netconvert", path=str(Path(sys.executable).parent))
    if found:
        return found
    try:
        import sumo  # the eclipse-sumo wheel ships the binaries
    except ImportError as e:
        raise RuntimeError("netconvert not found: install eclipse-sumo (pip install eclipse-sumo)") from e
    return str(Path(sumo.SUMO_HOME) / "bin" / "netconvert")


def run_netconvert(args: list[str]) -> None:
    """Run netconvert with these arguments; a failure is one RuntimeError holding its stderr."""
    cmd = [netconvert_binary(), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"netconvert failed ({' '.join(cmd)}):\n{proc.stderr}")
