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


# what browsers play: H.264 or VP9 (MP4 or WebM), VP8 (WebM); never MPEG-4 Part 2 ('mp4v', 'FMP4')
BROWSER_FOURCCS = {"avc1", "h264", "H264", "VP90", "vp09", "VP80"}


def decode(path: Path) -> tuple[list[np.ndarray], str]:
    """Every frame of a video file as OpenCV decodes it, and the stream's fourcc ('' for a GIF)."""
    import cv2
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), f"OpenCV cannot open {path}"
    code = int(cap.get(cv2.CAP_PROP_FOURCC))
    fourcc = "".join(chr((code >> 8 * i) & 255) for i in range(4)) if code else ""
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    return frames, fourcc


def record(tmp_path: Path, name: str, seconds: int = 100) -> tuple[subprocess.CompletedProcess, Path]:
    out = tmp_path / name
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "grid2x2_baselines",
                           "--controller", "max-pressure", "--episodes", "2", "--video", str(out),
                           "--set", f"scenario.episode_seconds={seconds}"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, out


def test_video_has_one_frame_per_decision_with_every_signal_in_a_format_browsers_play(tmp_path):
    proc, out = record(tmp_path, "grid.mp4")
    frames, fourcc = decode(out)
    # H.264 where this OpenCV has an encoder for it, else VP9 in the same .mp4: never mp4v
    assert fourcc in BROWSER_FOURCCS, f"{out} is {fourcc!r}, which browsers do not play"
    # the first episode only: the reset picture and one per 5 s decision of its 100 s
    assert len(frames) == 1 + 100 // 5
    h, w, _ = frames[0].shape
    assert (w, h) == (2 * 240, 28 + 2 * (240 + 22)), "a 2x2 tiling of the four signals' pictures"
    codec = "H.264" if fourcc in ("avc1", "h264", "H264") else "VP9"
    assert f"video: {out} ({codec}, 21 frames of max-pressure's first episode)" in proc.stderr
    # traffic moves: late frames differ from the first
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.1
    # OpenCV's probing of encoders it lacks does not reach the user's terminal
    assert "h264_v4l2m2m" not in proc.stderr and "Could not open codec" not in proc.stderr


def test_webm_is_vp9_and_gif_an_animated_gif_with_every_frame(tmp_path):
    proc, webm = record(tmp_path, "grid.webm", seconds=50)
    frames, fourcc = decode(webm)
    assert fourcc in ("VP90", "VP80") and len(frames) == 11
    proc, gif = record(tmp_path, "grid.gif", seconds=50)
    frames_gif, _ = decode(gif)
    assert gif.read_bytes()[:6] == b"GIF89a" and len(frames_gif) == 11
    assert f"video: {gif} (animated GIF, 11 frames" in proc.stderr
    # the same pictures (a palette of 256 colours per frame: close, not equal)
    assert np.abs(frames_gif[-1].astype(int) - frames[-1].astype(int)).mean() < 8


def test_without_an_encoder_the_video_falls_back_to_an_animated_gif(tmp_path, monkeypatch):
    """An OpenCV build with no encoder for the suffix (some have neither H.264 nor VP9): the episode
    is written as OUT.gif beside the name asked for, and the recorder says so."""
    from dist_tlc.tools import video
    monkeypatch.setitem(video.CODECS, ".mp4", [("ZZZZ", "no such codec")])

    class Net:
        n_agents, agents = 1, ["C"]

        def render(self, k):
            return np.full((128, 128), 40 * self.t, np.uint8)
    net = Net()
    rec = video.VideoRecorder(tmp_path / "run.mp4", "test", fps=4)
    for t in range(5):
        net.t = t
        rec(net, {"sim_time": 5.0 * t, "queue": [t], "green": [0], **({"episode_metrics": {}} if t == 4 else {})})
    assert rec.path == tmp_path / "run.gif" and not (tmp_path / "run.mp4").exists()
    assert rec.codec.startswith("animated GIF: this OpenCV has no no such codec encoder for .mp4")
    frames, _ = decode(rec.path)
    assert len(frames) == 5


def test_video_refuses_an_unknown_container(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "smoke", "--controller",
                           "actuated", "--episodes", "1", "--video", str(tmp_path / "x.mov")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "write .mp4, .webm or .gif (browsers play them) or .avi" in proc.stderr
