"""Faults the launcher must survive: an actor killed mid-run is restarted under the same id."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dist_tlc.rundir import RunDir, load_checkpoint

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def _spawned_children(pid: int) -> list[int]:
    """Actor/evaluator processes started by multiprocessing 'spawn' under the launcher."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (entry / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd:
            out.append(int(entry.name))
    return out


def test_sigkill_of_an_actor_mid_run_is_restarted(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(SMOKE),
                             "--workers", "2", "--max-steps", "1500", "--run-dir", str(run),
                             "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0",
                             "--set", "train.checkpoint_every=20"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not RunDir(run).checkpoints():
            time.sleep(0.5)  # wait until training is under way
        assert RunDir(run).checkpoints(), "no checkpoint before the kill"
        updates_before = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["updates"]
        victims = _spawned_children(proc.pid)
        assert len(victims) == 2, victims
        os.kill(victims[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-3000:]
    log = (run / "log.txt").read_text()
    assert "restarting it under the same id" in log
    c = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
    assert c["steps"] >= 1500 and c["updates"] > updates_before
    assert set(c["contributions"]) == {"0", "1"}
