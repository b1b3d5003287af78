"""Watch an agent: an episode as a video of the camera pictures the agents decide on.

One video frame per decision (delta_t simulated seconds): every controlled signal's camera frame,
upscaled and tiled (up to `max_signals`, in the network's order), each under a caption with its
id, current green and queue, and a header with the controller, simulated time and network-wide
queue. At the default 4 frames a second a 5 s decision step plays at 20x real time.

    dist-tlc evaluate --controller checkpoint:runs/grid --episodes 1 --video grid.mp4

The frames are what the agents see, so a camera policy's world can be checked by eye; the
observation itself is not changed (an env with vector observations renders them just for this).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

TILE = 240  # pixels per signal panel
HEADER = 28
CAPTION = 22


class VideoRecorder:
    """Call with (net, info) after reset and after every step (run_episodes' `watch`); writes the
    first episode it sees to `path` and ignores the rest. close() finishes the file."""

    def __init__(self, path: str | Path, controller: str, fps: float = 4.0, max_signals: int = 16):
        import cv2
        self.cv2 = cv2
        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".avi"):
            raise ValueError(f"--video {self.path}: write .mp4 or .avi")
        if fps <= 0:
            raise ValueError(f"video fps must be > 0, got {fps}")
        self.controller, self.fps, self.max_signals = controller, fps, max_signals
        self.writer = None
        self.frames = 0
        self.done = False

    def __call__(self, net: Any, info: dict[str, Any]) -> None:
        if self.done:
            return
        self._write(self._compose(net, info))
        if "episode_metrics" in info:
            self.close()

    def _compose(self, net: Any, info: dict[str, Any]) -> np.ndarray:
        cv2 = self.cv2
        n = min(net.n_agents, self.max_signals)
        cols = math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        h, w = HEADER + rows * (TILE + CAPTION), cols * TILE
        img = np.full((h, w, 3), 32, np.uint8)
        queue = np.asarray(info.get("queue", np.zeros(n)))
        green = np.asarray(info.get("green", np.zeros(n, np.int64)))
        shown = "" if net.n_agents <= n else f" (first {n} of {net.n_agents} signals)"
        header = (f"{self.controller}   t = {float(info.get('sim_time', 0.0)):.0f} s   "
                  f"queue {int(queue.sum())} veh{shown}")
        cv2.putText(img, header, (8, HEADER - 9), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        for k in range(n):
            r, c = divmod(k, cols)
            y, x = HEADER + r * (TILE + CAPTION), c * TILE
            frame = net.render(k)
            tile = cv2.resize(frame, (TILE, TILE), interpolation=cv2.INTER_NEAREST)
            img[y:y + TILE, x:x + TILE] = tile[:, :, None] if tile.ndim == 2 else tile[:, :, :3]
            caption = f"{net.agents[k]}  green {int(green[k]) if k < len(green) else '?'}  queue {int(queue[k])}"
            cv2.putText(img, caption, (x + 6, y + TILE + CAPTION - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                        (230, 230, 120), 1, cv2.LINE_AA)
        return img

    def _write(self, img: np.ndarray) -> None:
        cv2 = self.cv2
        if self.writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fourcc = cv2.VideoWriter_fourcc(*("mp4v" if self.path.suffix.lower() == ".mp4" else "MJPG"))
            self.writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (img.shape[1], img.shape[0]))
            if not self.writer.isOpened():
                raise RuntimeError(f"OpenCV cannot write {self.path} (no encoder for {self.path.suffix} in this build)")
            self.size = (img.shape[1], img.shape[0])
        self.writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self.writer is not None and not self.done:
            self.writer.release()
        self.done = True


def video_paths(path: Path, controllers: list[str]) -> list[Path]:
    """One file per controller: PATH itself for one, PATH with the controller's name for several."""
    if len(controllers) == 1:
        return [path]
    from ..episodes import file_safe
    return [path.with_name(f"{path.stem}_{file_safe(c)}{path.suffix}") for c in controllers]
