"""dist_tlc/procs.py: a run's processes come from the fork server, yet each looks spawned."""
from __future__ import annotations

import os
import sys

import pytest

from dist_tlc import procs


def _report(queue, key: str) -> None:
    import numpy as np
    queue.put({"env": os.environ.get(key), "draw": int(np.random.randint(1 << 62)),
               "libsumo": "libsumo" in sys.modules, "torch": "torch" in sys.modules,
               "watching": procs.parent_alive(0), "name": open("/proc/self/comm").read().strip()})


@pytest.mark.skipif(procs.start_method() != "forkserver", reason="no fork server here")
def test_children_get_this_processs_environment_now_a_fresh_numpy_seed_and_no_libsumo(monkeypatch):
    ctx = procs.context()
    queue = ctx.Queue()
    first = procs.process(_report, (queue, "DIST_TLC_TEST_VAR"))
    first.start()  # starts the fork server (if this process had none) before the variable is set
    a = queue.get(timeout=120)
    first.join(30)
    monkeypatch.setenv("DIST_TLC_TEST_VAR", "set after the server started")
    children = [procs.process(_report, (queue, "DIST_TLC_TEST_VAR")) for _ in range(2)]
    for c in children:
        c.start()
    b, c = (queue.get(timeout=60) for _ in children)
    for child in children:
        child.join(30)
    assert a["env"] is None and b["env"] == c["env"] == "set after the server started"
    assert len({a["draw"], b["draw"], c["draw"]}) == 3  # not the server's one numpy state
    # preloaded once in the server: torch is there before the target runs, libsumo never is
    assert all(r["torch"] and not r["libsumo"] for r in (a, b, c))
    assert all(r["watching"] and r["name"] == procs.STARTING_NAME for r in (a, b, c))
    assert all(child.exitcode == 0 for child in [first, *children])


def test_parent_alive_watches_the_starter_not_the_parent(monkeypatch):
    monkeypatch.setattr(procs, "_starter", (os.getpid(), procs._start_time(os.getpid())))
    assert procs.parent_alive(12345)  # ourselves: alive, whatever our parent is
    monkeypatch.setattr(procs, "_starter", (os.getpid(), "0"))  # the pid, but another start time: reused
    assert not procs.parent_alive(os.getppid())
    monkeypatch.setattr(procs, "_starter", None)  # not started by procs.process: the parent, as before
    assert procs.parent_alive(os.getppid()) and not procs.parent_alive(os.getppid() + 1)


def test_the_start_method_can_be_spawn_and_nothing_else(monkeypatch):
    monkeypatch.setenv("DIST_TLC_START_METHOD", "spawn")
    assert procs.start_method() == "spawn" and procs.context().get_start_method() == "spawn"
    monkeypatch.setenv("DIST_TLC_START_METHOD", "fork")
    with pytest.raises(ValueError, match="DIST_TLC_START_METHOD='fork'"):
        procs.start_method()


@pytest.mark.slow
def test_bench_start_times_both_methods_per_count(tmp_path):
    """`dist-tlc bench start`: one row per process count with both methods' seconds and their ratio."""
    import json
    import subprocess

    out = tmp_path / "start.json"
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "bench", "start", "--processes", "1", "--repeats", "1",
                           "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(out.read_text())["rows"]
    assert [r["processes"] for r in rows] == [1]
    assert rows[0]["spawn_s"] > 0 and rows[0]["forkserver_s"] > 0
    assert rows[0]["ratio"] == pytest.approx(rows[0]["spawn_s"] / rows[0]["forkserver_s"])


@pytest.mark.skipif(procs.start_method() != "forkserver", reason="no fork server here")
def test_start_early_has_the_fork_server_importing_before_any_process_is_asked_for():
    """`train` calls procs.start_early() right after reading its config: the server (named once its
    imports are done) is up while the starting process has not imported torch or made a process."""
    import subprocess
    code = ("import sys, time\n"
            "from dist_tlc import procs\n"
            "from dist_tlc.tools.soak import descendants, process_table\n"
            "import os\n"
            "procs.start_early()\n"
            "deadline = time.monotonic() + 60\n"
            "while time.monotonic() < deadline:\n"
            "    names = [p.name for p in descendants(process_table(), os.getpid())[1:]]\n"
            "    if procs.SERVER_NAME in names:\n"
            "        break\n"
            "    time.sleep(0.1)\n"
            "print(procs.SERVER_NAME in names, 'torch' in sys.modules)\n")  # beside it: the resource tracker
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "True False", out.stdout
