"""Files written whole or not at all: the one helper behind every checkpoint, small JSON record
(latest.json, best.json, run.json, soak.json), rolled-back CSV and CURVE key file (stdlib only).

A reader, or a crash at any instant (SIGKILL, power loss after the fsync), sees the old file or
the whole new one, never part of one; a failed write (a full disk) leaves no temporary file
behind and the old file untouched.
"""
from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import IO, Any, Callable

TMP_SUFFIX = ".tmp"


def atomic_write(path: str | os.PathLike, data: bytes | str | Callable[[IO[bytes]], Any], *, mode: int = 0o666,
                 exclusive: bool = False) -> Path:
    """Write `data` (bytes, text, or a function writing to a binary file) to `path`.

    The temporary file `<path>.<pid>.tmp` beside it (one per process: two writers never share
    one) is created with os.open(O_CREAT | O_EXCL, `mode`),
    so it has its final permissions from the first byte (0o600 for a secret; the umask applies),
    written, fsynced, then renamed over `path`, and the folder fsynced so the rename survives a
    crash. exclusive: `path` must not exist (FileExistsError if it does, even when another
    process creates it meanwhile: the final name is made with link(), which never replaces).
    On any error the temporary file is removed and the error raised."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}{TMP_SUFFIX}")
    tmp.unlink(missing_ok=True)  # left by a killed process of the same pid: never written through, never trusted
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), mode)
    try:
        with os.fdopen(fd, "wb") as f:
            if callable(data):
                data(f)
            else:
                f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        if exclusive:
            os.link(tmp, path)  # FileExistsError if path exists: never replaces it
            tmp.unlink()
        else:
            os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)
    return path


def fsync_dir(folder: str | os.PathLike) -> None:
    """Make a rename or a new name in `folder` durable (a no-op where folders cannot be opened)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_json(path: str | os.PathLike, obj: Any, *, exclusive: bool = False, indent: int | None = 1) -> Path:
    """`obj` as JSON in `path`, atomically (atomic_write)."""
    return atomic_write(path, json.dumps(obj, indent=indent, default=str) + "\n", exclusive=exclusive)


def read_json(path: str | os.PathLike) -> Any:
    """The JSON in `path`; OSError if it cannot be read, ValueError if it is not (whole) JSON."""
    return json.loads(Path(path).read_text())
