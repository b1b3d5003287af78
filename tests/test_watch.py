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


@pytest.mark.slow
def test_the_traci_backend_runs_the_same_episode_as_libsumo():
    fast, socket, second = run_episode("libsumo"), run_episode("traci"), run_episode("second")
    assert fast["vehicles_finished"] > 0
    assert socket == fast
    assert second == fast, "a second env of the process (TraCI beside an open libsumo env) runs the same episode"


@pytest.mark.slow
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


@pytest.mark.slow
def test_video_has_one_frame_per_decision_with_every_signal_in_a_format_browsers_play(tmp_path):
    proc, out = record(tmp_path, "grid.mp4")
    frames, fourcc = decode(out)
    # H.264 where this OpenCV has an encoder for it, else VP9 in the same .mp4: never mp4v
    assert fourcc in BROWSER_FOURCCS, f"{out} is {fourcc!r}, which browsers do not play"
    # the first episode only: the reset picture and one per 5 s decision of its 100 s
    assert len(frames) == 1 + 100 // 5
    h, w, _ = frames[0].shape
    # a 2x2 tiling of the four signals' 128 px pictures, each enlarged x3 (whole factor: every camera pixel
    # a 3x3 block), under a header and above the colour key
    assert w == 2 * 3 * 128 and 2 * 3 * 128 + 2 * 20 < h < 2 * 3 * 128 + 200, (w, h)
    assert w % 2 == 0 and h % 2 == 0, "the encoders want even sizes"
    # the stop-line bars in colour: green and red pixels (OpenCV decodes to BGR), not only grey levels
    late = frames[-1].astype(int)
    b, g, r = late[..., 0], late[..., 1], late[..., 2]
    assert ((g > 150) & (r < 100) & (b < 110)).sum() > 50, "no green signal bars in the video"
    assert ((r > 150) & (g < 90) & (b < 90)).sum() > 50, "no red signal bars in the video"
    codec = "H.264" if fourcc in ("avc1", "h264", "H264") else "VP9"
    assert f"video: {out} ({codec}, 21 frames of max-pressure's first episode)" in proc.stderr
    # traffic moves: late frames differ from the first
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).mean() > 0.1
    # OpenCV's probing of encoders it lacks does not reach the user's terminal
    assert "h264_v4l2m2m" not in proc.stderr and "Could not open codec" not in proc.stderr


@pytest.mark.slow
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


@pytest.mark.slow
def test_video_refuses_an_unknown_container(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "smoke", "--controller",
                           "actuated", "--episodes", "1", "--video", str(tmp_path / "x.mov")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "write .mp4, .webm or .gif (browsers play them) or .avi" in proc.stderr


def longest_run(row: np.ndarray) -> int:
    edges = np.flatnonzero(np.diff(np.r_[0, row.astype(int), 0]))  # starts, ends, starts, ends...
    return int((edges[1::2] - edges[0::2]).max(initial=0))


class FakeNet:
    """Four signals of a 2x2 grid in the network's order A0, A1, B0, B1 (A0 south-west, A1 north-west),
    each rendering one fixed 128 px frame: a road, a vehicle at a spot of its own, a green and a red bar."""
    agents = ["A0", "A1", "B0", "B1"]
    n_agents = 4
    begin = 25200.0

    def __init__(self):
        from types import SimpleNamespace

        from dist_tlc.camera import ROAD, SIGNAL_LEVEL, VEHICLE
        self.cfg = SimpleNamespace(fov_m=100.0)
        self.signals = [SimpleNamespace(center=c, n_greens=2) for c in ((0, 0), (0, 200), (200, 0), (200, 200))]
        self.frames = []
        for k in range(4):
            f = np.zeros((128, 128), np.uint8)
            f[60:68, :] = ROAD
            f[62:64, 10 + 20 * k:14 + 20 * k] = VEHICLE  # a car of 2x4 camera pixels, where only agent k has one
            f[58, 50:54], f[69, 70:74] = SIGNAL_LEVEL["G"], SIGNAL_LEVEL["r"]
            self.frames.append(f)
        self.copies = [f.copy() for f in self.frames]

    def render(self, k):
        return self.frames[k]  # the env's own array: the recorder must not draw on it


def test_video_frame_enlarges_a_coloured_copy_by_a_whole_factor_in_map_order_with_a_scale_bar(tmp_path):
    from dist_tlc.camera import ROAD, SIGNAL_LEVEL, VEHICLE
    from dist_tlc.tools import video
    net = FakeNet()
    rec = video.VideoRecorder(tmp_path / "v.gif", "test")
    img = rec._compose(net, {"sim_time": 25596.0, "queue": [1, 2, 3, 4], "green": [0, 1, 0, 1]})
    for k in range(4):
        assert np.array_equal(net.frames[k], net.copies[k]), "the observation frame was drawn on"
    tile = 3 * 128  # 128 px frames, two per row: x3 makes a panel of >= 320 px and a row of >= 640 px
    assert img.shape[1] == 2 * tile and img.shape[0] % 2 == 0 and img.shape[1] % 2 == 0
    # panels north to south, west to east: A1 B1 over A0 B0, each its frame coloured and x3 (nearest)
    for (r, c), k in {(0, 0): 1, (0, 1): 3, (1, 0): 0, (1, 1): 2}.items():
        y, x = video.HEADER + r * (tile + video.CAPTION), c * tile
        panel = img[y + 1:y + tile - 1, x + 1:x + tile - 1]  # inside the panel's 1 px frame
        expected = np.kron(video.colour(net.frames[k]), np.ones((3, 3, 1), np.uint8))[1:-1, 1:-1]
        assert np.array_equal(panel, expected), f"panel {r},{c} is not agent {net.agents[k]}'s frame x3"
    # the colours are one per grey level, vehicles white, bars green and red
    assert tuple(video.colour(np.array([[VEHICLE]]))[0, 0]) == (255, 255, 255)
    assert tuple(video.colour(np.array([[SIGNAL_LEVEL["G"]]]))[0, 0]) == video.COLOURS[SIGNAL_LEVEL["G"]]
    levels = [0, ROAD, VEHICLE, *SIGNAL_LEVEL.values()]
    assert len({tuple(video.colour(np.array([[v]], np.uint8))[0, 0]) for v in set(levels)}) == len(set(levels))
    # a car of 2x4 camera pixels is a 6x12 white block in the video
    y, x = video.HEADER + tile + video.CAPTION, 0  # agent A0's panel (south-west)
    car = (img[y:y + tile, x:x + tile] == 255).all(axis=-1)
    rows, cols = np.nonzero(car)
    assert (rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) == (6, 12)
    # the scale bar in the key below the panels: 50 m of a +-100 m camera on 384 px = 96 px of white
    key = img[video.HEADER + 2 * (tile + video.CAPTION):]
    white = (key == 255).all(axis=-1)
    assert max(longest_run(row) for row in white) == 96, "no 96 px scale bar for 50 m"
    assert video.scale_bar_m(100.0) == 50 and video.scale_bar_m(30.0) == 10 and video.scale_bar_m(250.0) == 100
