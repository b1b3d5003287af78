"""SUMO's programs and tools (netconvert, netgenerate, duarouter, sumo, randomTrips.py ...) and its
SUMO_HOME, found and run one way for every network this project builds and every process it starts:
the one place that looks SUMO up."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Mapping


def sumo_home(what: str = "SUMO") -> Path:
    """SUMO_HOME of the eclipse-sumo wheel, which ships SUMO's programs (bin/) and tools (tools/);
    a RuntimeError naming `what` when the wheel is not installed."""
    try:
        import sumo
    except ImportError as e:
        raise RuntimeError(f"{what} not found: install eclipse-sumo (pip install eclipse-sumo)") from e
    return Path(sumo.SUMO_HOME)


def sumo_binary(name: str) -> str:
    """A SUMO program on PATH, beside this Python (a venv's bin/), or inside the eclipse-sumo wheel."""
    found = shutil.which(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    if found:
        return found
    return str(sumo_home(name) / "bin" / name)


def sumo_environ(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """`env` (default: this process's environment) with SUMO_HOME set where it is not, for a program
    that insists on it (sumo-rl): the wheel's, or still unset when there is no wheel."""
    out = dict(os.environ if env is None else env)
    if "SUMO_HOME" not in out:
        try:
            out["SUMO_HOME"] = str(sumo_home())
        except RuntimeError:
            pass
    return out


def sumo_tool(script: str) -> Path:
    """One of the Python scripts under SUMO_HOME/tools (e.g. "randomTrips.py")."""
    path = sumo_home(script) / "tools" / script
    if not path.exists():
        raise RuntimeError(f"{script} not found under {path.parent}")
    return path


def netconvert_binary() -> str:
    return sumo_binary("netconvert")


def run_sumo(cmd: list[str], cwd: Path | None = None) -> None:
    """Run a SUMO program or tool (cmd[0] a path; a .py runs with this Python); a failure is one
    RuntimeError holding its output."""
    if cmd[0].endswith(".py"):
        cmd = [sys.executable, *cmd]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        name = Path(cmd[1] if cmd[0] == sys.executable else cmd[0]).name
        raise RuntimeError(f"{name} failed ({' '.join(map(str, cmd))}):\n{proc.stderr}{proc.stdout}")


def run_netconvert(args: list[str]) -> None:
    """Run netconvert with these arguments; a failure is one RuntimeError holding its stderr."""
    run_sumo([netconvert_binary(), *args])
