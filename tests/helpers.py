"""Small helpers shared by several test files (conftest.py puts this directory on sys.path)."""
from __future__ import annotations

import socket
from pathlib import Path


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
