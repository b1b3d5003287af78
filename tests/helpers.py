"""Small helpers shared by several test files (conftest.py puts this directory on sys.path)."""
from __future__ import annotations

import importlib.util
import socket
import sys
from pathlib import Path
from types import ModuleType

LAUNCH = Path(__file__).resolve().parent.parent / "launch"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def proc_parent_and_group(entry: Path) -> tuple[int, int] | None:
    """(parent pid, process group) of /proc/<pid>, or None once the process is gone.

    Fields 4 and 5 of /proc/<pid>/stat; the command name before them is in parentheses and may
    hold spaces, so split after the last ')'."""
    try:
        fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[1]), int(fields[2])
    except (OSError, IndexError, ValueError):
        return None


def load_launch_script(name: str) -> ModuleType:
    """Import launch/<name>.py as a module (its `import _path` needs launch/ on sys.path)."""
    if str(LAUNCH) not in sys.path:
        sys.path.insert(0, str(LAUNCH))
    spec = importlib.util.spec_from_file_location(name, LAUNCH / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
