"""Watch an agent: an episode as a video of the camera pictures the agents decide on.

One video frame per decision (delta_t simulated seconds): every controlled signal's camera frame,
upscaled and tiled (up to `max_signals`, in the network's order), each under a caption with its
id, current green and queue, and a header with the controller, simulated time and network-wide
queue. At the default 4 frames a second a 5 s decision step plays at 20x real time.

    dist-tlc evaluate --controller checkpoint:runs/grid --episodes 1 --video grid.mp4

The frames are what the agents see, so a camera policy's world can be checked by eye; the
observation itself is not changed (an env with vector observations renders them just for this).

Formats a browser plays, by the file's suffix, each the first this OpenCV build can encode:
- .mp4: H.264 ('avc1'); else VP9 in MP4 ('vp09', Chrome, Firefox, Edge; the pip wheels of
  opencv-python have no H.264 encoder); else an animated GIF beside it (OUT.gif).
- .webm: VP9 ('VP90'), else VP8 ('VP80'); else an animated GIF beside it.
- .gif: an animated GIF (Pillow), one palette per frame, looping.
- .avi: Motion-JPEG, for players other than browsers.
MPEG-4 Part 2 ('mp4v', what OpenCV writes into an .mp4 by default) is never used: browsers do not
play it. `VideoRecorder.codec` and `.path` say what was written.
"""
from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import Any, Iterator

import numpy as np

# suffix -> (fourcc, codec name) to try in order; "gif" is the fallback that needs no encoder
CODECS = {".mp4": [("avc1", "H.264"), ("vp09", "VP9")], ".webm": [("VP90", "VP9"), ("VP80", "VP8")],
          ".avi": [("MJPG", "Motion-JPEG")], ".gif": []}

TILE = 240  # pixels per signal panel
HEADER = 28
CAPTION = 22


class VideoRecorder:
    """Call with (net, info) after reset and after every step (run_episodes' `watch`); writes the
    first episode it sees to `path` and ignores the rest. close() finishes the file."""

    def __init__(self, path: str | Path, controller: str, fps: float = 4.0, max_signals: int = 16):
        import cv2
        self.cv2 = cv2
        self.path = self.asked = Path(path)
        if self.path.suffix.lower() not in CODECS:
            raise ValueError(f"--video {self.path}: write .mp4, .webm or .gif (browsers play them) or .avi")
        if fps <= 0:
            raise ValueError(f"video fps must be > 0, got {fps}")
        self.controller, self.fps, self.max_signals = controller, fps, max_signals
        self.writer = None
        self.gif: list[Any] | None = None  # the GIF's frames (palette images), written at close
        self.codec = ""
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
        if self.writer is None and self.gif is None:
            self._open(img.shape[1], img.shape[0])
        if self.gif is not None:
            from PIL import Image
            self.gif.append(Image.fromarray(img).quantize(colors=256, method=Image.Quantize.MEDIANCUT))
        else:
            self.writer.write(self.cv2.cvtColor(img, self.cv2.COLOR_RGB2BGR))
        self.frames += 1

    def _open(self, width: int, height: int) -> None:
        """The first encoder of the suffix's list that this OpenCV has, else an animated GIF (OUT.gif)."""
        cv2 = self.cv2
        self.path.parent.mkdir(parents=True, exist_ok=True)
        suffix = self.path.suffix.lower()
        for fourcc, name in CODECS[suffix]:
            with _quiet_stderr():  # OpenCV and FFmpeg name every encoder they could not open
                writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*fourcc), self.fps, (width, height))
            if writer.isOpened():
                self.writer, self.codec = writer, name
                return
            writer.release()
        if suffix == ".avi":
            raise RuntimeError(f"OpenCV cannot write {self.path} (no Motion-JPEG encoder in this build)")
        try:
            import PIL  # noqa: F401  (matplotlib's dependency)
        except ImportError:
            raise RuntimeError(f"--video {self.asked}: this OpenCV has no {'/'.join(n for _, n in CODECS[suffix])} "
                               "encoder, and an animated GIF needs Pillow (pip install pillow)") from None
        if suffix != ".gif":
            with contextlib.suppress(OSError):
                self.path.unlink()  # what a failed writer may have left
            self.path = self.path.with_suffix(".gif")
        self.gif, self.codec = [], "animated GIF" + ("" if suffix == ".gif" else
                                                     f": this OpenCV has no {'/'.join(n for _, n in CODECS[suffix])} "
                                                     f"encoder for {suffix}")

    def close(self) -> None:
        if self.done:
            return
        if self.writer is not None:
            self.writer.release()
        elif self.gif:
            self.gif[0].save(self.path, save_all=True, append_images=self.gif[1:], loop=0,
                             duration=max(int(round(1000 / self.fps)), 20), disposal=1)
            self.gif = []
        self.done = True


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """File descriptor 2 to /dev/null for a moment (encoder probing prints from C, past sys.stderr)."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def video_paths(path: Path, controllers: list[str]) -> list[Path]:
    """One file per controller: PATH itself for one, PATH with the controller's name for several."""
    if len(controllers) == 1:
        return [path]
    from ..episodes import file_safe
    return [path.with_name(f"{path.stem}_{file_safe(c)}{path.suffix}") for c in controllers]
