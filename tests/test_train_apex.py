"""Ape-X end to end: 2-worker run filling replay from both actors, debug determinism, learning."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from dist_tlc.config import load_config
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.wiring import run_debug

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
pytestmark = pytest.mark.sumo
APEX = {"train.algo": "apex", "apex.min_replay": 40, "apex.capacity": 2000, "apex.batch_size": 8,
        "apex.send_every": 8, "apex.n_step": 2, "apex.target_sync_every": 20, "train.eval_every_episodes": 0,
        "train.log_every_seconds": 600.0}


@pytest.mark.slow
def test_apex_debug_is_deterministic_and_updates(tmp_path):
    cfg = load_config(SMOKE, {**APEX, "train.max_steps": 120, "train.runs_dir": str(tmp_path)})
    a = run_debug(cfg, RunDir(tmp_path / "a"), echo=False)
    b = run_debug(cfg, RunDir(tmp_path / "b"), echo=False)
    assert a.core.updates == b.core.updates > 0
    assert len(a.core.replay) == len(b.core.replay) >= 100
    for x, y in zip(a.core.model.parameters(), b.core.model.parameters()):
        assert torch.equal(x, y)
    # the target network is a separate copy, synced every 20 updates
    assert a.core.target is not a.core.model


@pytest.mark.slow
def test_apex_two_worker_run_fills_replay_from_both_actors(tmp_path):
    run = tmp_path / "apex"
    sets = [x for k, v in {**APEX, "train.checkpoint_every": 5}.items() for x in ("--set", f"{k}={v!r}" if isinstance(v, str) else f"{k}={v}")]
    sets = [s.replace("'", '"') for s in sets]
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(SMOKE), "--workers", "2",
                           "--max-steps", "400", "--run-dir", str(run), *sets],
                          capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    state = load_checkpoint(RunDir(run).checkpoints()[-1])
    c = state["counters"]
    assert c["steps"] >= 400 and c["updates"] > 0
    assert set(c["contributions"]) == {"0", "1"} and min(c["contributions"].values()) > 0
    assert "target" in state and "optimizer" in state


@pytest.mark.slow
def test_apex_learns_one_axis_demand_better_than_random(tmp_path):
    from learning import train_and_compare
    trained, rand = train_and_compare(tmp_path, "apex", 600)
    assert trained < 0.5 * rand, (trained, rand)
