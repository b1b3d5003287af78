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


FLOAT32_EPS = 2.0**-23  # torch.finfo(torch.float32).eps
# Two float32 computations of the same gradient (a batched forward/backward against a
# hand-written one) differ by summation-order noise, which depends on the CPU's kernels: seen up
# to ~25 eps x the tensor's largest element. 1024 eps x that scale leaves room for other CPUs and
# still flags a 1% change of one loss term's coefficient by a wide margin
# (tests/test_train_a3c.py checks both).
FLOAT32_NOISE_ULPS = 1024


def float32_mismatch(got, want, ulps: float = FLOAT32_NOISE_ULPS) -> float:
    """max |got - want| as a multiple of the float32 noise allowed for `want` (ulps x eps x max|want|):
    <= 1 is the same value up to summation order, > 1 is a different value."""
    scale = float(want.abs().max())
    err = float((got - want).abs().max())
    if scale == 0.0:
        return 0.0 if err == 0.0 else float("inf")
    return err / (ulps * FLOAT32_EPS * scale)
