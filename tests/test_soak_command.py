"""`dist-tlc soak` end to end, tiny: the soak starts the package's own `train` command (not
launch/train.py by path, which an installed wheel does not have), from a folder that is not the
checkout, SIGKILLs the actor once and sees it come back."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def test_dist_tlc_soak_runs_train_as_a_module_from_any_folder(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    # one kill at 9-11 s, which may be taken until the quiet tail (19 s); with 0.3 minutes and a kill
    # at 6-8 s (window until 13 s) an actor still starting on a loaded machine was not alive in time
    # (before actors were forked from a fork server, and `train` imported torch before parsing)
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "soak", "--config", "smoke", "--minutes", "0.45",
                           "--workers", "1", "--kill-every", "9:11", "--quiet-tail", "8", "--warmup", "0",
                           "--window", "3", "--sample-every", "1", "--grace", "60", "--out", "run",
                           "--set", 'env.observation="vector"'],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    soak = json.loads((tmp_path / "run" / "soak" / "soak.json").read_text())
    command = soak["raw"]["command"]
    assert command[:4] == [sys.executable, "-m", "dist_tlc", "train"]
    assert not any("launch" in part for part in command)
    s = soak["summary"]
    assert s["exit_code"] == 0 and s["failures"] == []
    assert s["kills_done"] == s["kills_planned"] == 1
    assert s["updates"]["lost"] == 0
    assert (tmp_path / "run" / "checkpoints").is_dir()
