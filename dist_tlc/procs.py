"""The processes a run starts (actors, evaluators, the warm start's recorders): how they are made.

Each needs a fresh interpreter as far as SUMO is concerned (libsumo: one simulation per process), but
not a fresh import of torch, which costs ~3 s of a core per process: a 2-worker run with one
evaluator spent ~9 s of CPU importing before its first decision, a 64-actor host over 3 minutes. So
on Linux they are forked from multiprocessing's fork server, which imports torch and the package's
training modules once (never libsumo: `dist_tlc.env` imports it lazily, in the child) and forks a
clean copy per process. Where there is no fork server (Windows) or DIST_TLC_START_METHOD=spawn is
set, they are spawned as before.

A forked child differs from a spawned one in three ways, each undone by `_child` before the target
runs: it would inherit the fork server's environment variables (from when it started, not this
process's now), numpy's global random state (the same in every child), and its parent is the fork
server, not the process that started it. The server outlives that process while any child it forked
runs (each holds the server's liveness pipe), so a child cannot watch its parent: `parent_alive`
watches the process that started it, by pid and start time.
"""
from __future__ import annotations

import multiprocessing as mp
import os
from typing import Any, Callable

# what the fork server imports once: everything an actor, evaluator or recorder imports before its
# environment (a module that fails to import is skipped by multiprocessing, and the child imports it)
PRELOAD = ["dist_tlc._forkserver"]
SERVER_NAME = "dtlc-forkserver"  # the fork server in ps/top (Linux comm)
STARTING_NAME = "dtlc-starting"  # a child between its fork and its own name (actor_main names it)

_starter: tuple[int, str | None] | None = None  # in a child: the starting process's pid and start time


def start_method() -> str:
    wanted = os.environ.get("DIST_TLC_START_METHOD", "")
    if wanted:
        if wanted not in ("forkserver", "spawn"):
            raise ValueError(f"DIST_TLC_START_METHOD={wanted!r}: expected 'forkserver' or 'spawn'")
        return wanted
    return "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


def context() -> Any:
    """The multiprocessing context the run's processes come from."""
    method = start_method()
    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(PRELOAD)
    return ctx


def start_early() -> None:
    """Start the fork server now, not at the first process: its imports (~2-3 s of a core) then run
    beside this process's own set-up (importing torch, the learner, the warm start) instead of after
    it. Nothing where processes are spawned."""
    if start_method() == "forkserver":
        context()  # the preload list first
        from multiprocessing import forkserver
        forkserver.ensure_running()


def process(target: Callable[..., Any], args: tuple = (), kwargs: dict[str, Any] | None = None,
            name: str | None = None, daemon: bool | None = None) -> Any:
    """context().Process running target(*args, **kwargs) in this process's environment as it is now."""
    return context().Process(target=_child, args=(target, dict(os.environ), os.getpid(), args, kwargs or {}),
                             name=name, daemon=daemon)


def _child(target: Callable[..., Any], environ: dict[str, str], starter: int, args: tuple,
           kwargs: dict[str, Any]) -> Any:
    prepare_child(environ, starter)
    return target(*args, **kwargs)


def prepare_child(environ: dict[str, str], starter: int) -> None:
    """Make a forked child look spawned: the starting process's environment, numpy's global random
    state drawn afresh, and the process to watch (`starter`, by pid and start time)."""
    global _starter
    _starter = (starter, _start_time(starter))
    from .host import name_process
    name_process(STARTING_NAME)
    if os.environ != environ:
        os.environ.clear()
        os.environ.update(environ)
    import numpy as np
    np.random.seed()


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux /proc), or None where unreadable."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rpartition(")")[2].split()[19]
    except (OSError, IndexError):
        return None


def parent_alive(parent_pid: int) -> bool:
    """Whether the process that started this one still runs. In a child started by `process`: the
    starter, by pid and (Linux) start time, whoever our parent is; otherwise our parent is parent_pid."""
    if _starter is None:
        return os.getppid() == parent_pid
    pid, started = _starter
    if os.getppid() == pid:  # spawned: it is our parent
        return True
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, PermissionError):  # gone, or its pid now someone else's
        return False
    return started is None or _start_time(pid) == started
