"""Watching an agent: evaluate --video (what the agents see, as a video) and the TraCI backend
that --gui drives sumo-gui through (checked here with the plain `sumo` program: same episodes),
which is also what an env made beside another open one runs on (tests/test_multi_env.py)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.sumo

EPISODE = """
import json, sys
from dist_tlc.config import load_config
from dist_tlc.episodes import evaluate
if sys.argv[1] == "traci":
    from dist_tlc.env.network_env import use_traci
    use_traci("sumo")
cfg = load_config("grid2x2_baselines", {"scenario.episode_seconds": 300})
if sys.argv[1] == "second":  # another env holds libsumo: the episode's env runs its own sumo over TraCI
    from dist_tlc.env import make_network_env, network_env
    holder = make_network_env(cfg)
    holder.reset(seed=3)
row = evaluate(cfg, "max-pressure", 1, 1000000)[0]
if sys.argv[1] == "second":
    assert network_env._said_traci and holder._sumo is network_env.libsumo, "the episode ran over TraCI"
    holder.close()
print(json.dumps({k: row[k] for k in ("mean_waiting_time", "mean_delay", "vehicles_finished", "switches", "signals")}))
"""


def run_episode(backend: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", EPISODE, backend], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_traci_backend_runs_the_same_episode_as_libsumo():
    fast, socket, second = run_episode("libsumo"), run_episode("traci"), run_episode("second")
    assert fast["vehicles_finished"] > 0
    assert socket == fast
    assert second == fast, "a second env of the process (TraCI beside an open libsumo env) runs the same episode"


def test_gui_without_a_display_is_one_clear_error():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "smoke", "--controller", "actuated",
                           "--episodes", "1", "--gui"], cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: sumo-gui needs a display and DISPLAY is not set (over ssh: ssh -X; headless: evaluate --video "
        "OUT.mp4 records what the agents see)"]


def test_video_has_one_frame_per_decision_with_every_signal(tmp_path):
    import cv2
    out = tmp_path / "grid.mp4"
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "grid2x2_baselines",
                           "--controller", "max-pressure", "--episodes", "2", "--video", str(out),
                           "--set", "scenario.episode_seconds=100"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cap = cv2.VideoCapture(str(out))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    # the first episode only: the reset picture and one per 5 s decision of its 100 s
    assert len(frames) == 1 + 100 // 5
    h, w, _ = frames[0].shape
    assert (w, h) == (2 * 240, 28 + 2 * (240 + 22)), "a 2x2 tiling of the four signals' pictures"
    assert f"video: {out} (21 frames of max-pressure's first episode)" in proc.stderr
    # traffic moves: late frames differ from the first
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.1


def test_video_refuses_an_unknown_container(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "smoke", "--controller",
                           "actuated", "--episodes", "1", "--video", str(tmp_path / "x.gif")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "write .mp4 or .avi" in proc.stderr
