"""What a run prints: progress with the budget's share and time left, and evaluation lines at most
one per log interval (log.txt keeps every one)."""
from __future__ import annotations

import re

import pytest

from dist_tlc.config import load_config
from dist_tlc.rundir import RunDir
from dist_tlc.wiring import run_debug

pytestmark = pytest.mark.sumo


@pytest.mark.slow
def test_progress_shows_budget_and_best_and_throttles_evaluation_lines(tmp_path, capsys):
    cfg = load_config("smoke", {"train.algo": "a3c", "train.runs_dir": str(tmp_path), "train.eval_every_episodes": 1,
                                "train.eval_episodes": 1, "train.max_steps": 240, "train.log_every_seconds": 60.0,
                                "a3c.rollout_steps": 8, "train.tensorboard": False})
    rundir = RunDir(tmp_path / "run")
    rundir.write_config(cfg)
    run_debug(cfg, rundir, echo=True)
    out = capsys.readouterr().out
    logged = (rundir.path / "log.txt").read_text()
    assert len(re.findall(r"eval epoch \d+", logged)) >= 5, "every evaluation is in log.txt"
    assert len(re.findall(r"eval epoch \d+", out)) == 1, out  # one per 60 s interval on the terminal
    final = [line for line in out.splitlines() if line.startswith("[") and "steps 240" in line]
    assert final, out
    assert "| 100% of 240 steps |" in final[-1]
    assert re.search(r"eval delay [\d.]+ s \(epoch \d+; best [\d.]+ s at epoch \d+\)", final[-1]), final[-1]
    assert not (rundir.path / "tensorboard").exists(), "train.tensorboard = false writes nothing"
