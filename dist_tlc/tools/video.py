"""Watch an agent: an episode as a video of the camera pictures the agents decide on.

One video frame per decision (delta_t simulated seconds): every controlled signal's camera frame,
enlarged by a whole factor with nearest-neighbour (each camera pixel a square block, so a car of
two pixels at a big real junction stays a visible block) and tiled (up to `max_signals`, north to
south and west to east by the signals' positions, so a grid's video looks like its map), each under
a caption with its id, current green (the action index, of 0..greens-1) and queue; above, a header
with the controller, the simulated time (clock time and seconds into the episode where the
scenario starts later than 0) and the network-wide queue; below, the key: the colours and a scale
bar in metres (every panel has the same scale).
At the default 4 frames a second a 5 s decision step plays at 20x real time.

    dist-tlc evaluate --controller checkpoint:runs/grid --episodes 1 --video grid.mp4

The frames are what the agents see, so a camera policy's world can be checked by eye: the video
colours a copy of each frame (COLOURS: one colour per grey level of dist_tlc/camera.py, vehicles
white, stop-line bars green / yellow / red by the signal's state), which is one-to-one, and never
changes the observation (an env with vector observations renders the frames just for this).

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

from ..camera import BACKGROUND, ROAD, SIGNAL_LEVEL, VEHICLE

# suffix -> (fourcc, codec name) to try in order; "gif" is the fallback that needs no encoder
CODECS = {".mp4": [("avc1", "H.264"), ("vp09", "VP9")], ".webm": [("VP90", "VP9"), ("VP80", "VP8")],
          ".avi": [("MJPG", "Motion-JPEG")], ".gif": []}

# a signal's panel is its frame enlarged by a whole factor (nearest-neighbour: every camera pixel a
# square block, a 2-pixel car a sharp block): the smallest that makes a panel at least MIN_TILE and
# the row of panels at least MIN_WIDTH pixels wide, unless the row would get wider than MAX_WIDTH
MIN_TILE = 320
MIN_WIDTH = 640
MAX_WIDTH = 1600
HEADER = 32
CAPTION = 26
LEGEND_ROW = 22
FONT_SCALE = 0.5

# the camera's grey levels (dist_tlc/camera.py), coloured for the eye in the video's copy of each frame:
# the levels never share a value, so the colouring is one-to-one and the observation itself is untouched
COLOURS = {BACKGROUND: (18, 18, 18), ROAD: (92, 92, 92), VEHICLE: (255, 255, 255),
           SIGNAL_LEVEL["G"]: (40, 220, 60), SIGNAL_LEVEL["g"]: (20, 120, 40), SIGNAL_LEVEL["y"]: (250, 205, 0),
           SIGNAL_LEVEL["r"]: (230, 35, 35), SIGNAL_LEVEL["u"]: (255, 135, 0), SIGNAL_LEVEL["o"]: (70, 120, 255)}
LEGEND = [("vehicle", VEHICLE), ("road", ROAD), ("green", SIGNAL_LEVEL["G"]), ("green, yield", SIGNAL_LEVEL["g"]),
          ("yellow", SIGNAL_LEVEL["y"]), ("red", SIGNAL_LEVEL["r"])]
LEGEND_NOTE = "stop-line bars: the signal's state; the agent sees these as grey levels"
_LUT = np.repeat(np.arange(256, dtype=np.uint8)[:, None], 3, axis=1)
for _level, _rgb in COLOURS.items():
    _LUT[_level] = _rgb


def colour(frame: np.ndarray) -> np.ndarray:
    """A grey camera frame (H, W) as RGB (H, W, 3) in COLOURS (levels not in COLOURS stay grey); a new array."""
    return _LUT[frame] if frame.ndim == 2 else np.ascontiguousarray(frame[:, :, :3])


def upscale_factor(size: int, cols: int) -> int:
    """The whole factor a size x size frame is enlarged by, in a row of `cols` panels (MIN_TILE, MIN_WIDTH,
    MAX_WIDTH)."""
    want = max(math.ceil(MIN_TILE / size), math.ceil(MIN_WIDTH / (cols * size)), 1)
    fits = max(MAX_WIDTH // (cols * size), 1)
    return max(min(want, fits), 1)


def scale_bar_m(fov_m: float) -> float:
    """The video's scale bar: a round length (1, 2 or 5 x 10^k metres) up to half the camera's half-width."""
    from .netmap import round_length
    return round_length(0.5 * fov_m)


def tile_order(net: Any, n: int, cols: int) -> list[int]:
    """Agents 0..n-1 in the order of the panels (row by row): north to south in rows of `cols`, each
    row west to east, so a grid's video looks like its map; the network's order where the env has no
    signal positions."""
    try:
        centres = [tuple(float(v) for v in net.signals[k].center) for k in range(n)]
    except (AttributeError, IndexError, TypeError, ValueError):
        return list(range(n))
    by_y = sorted(range(n), key=lambda k: (-centres[k][1], centres[k][0]))
    rows = [sorted(by_y[i:i + cols], key=lambda k: centres[k][0]) for i in range(0, n, cols)]
    return [k for row in rows for k in row]


def clock(t: float) -> str:
    t = int(round(t)) % 86400
    return f"{t // 3600:02d}:{t // 60 % 60:02d}:{t % 60:02d}"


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

    def _text(self, img: np.ndarray, text: str, org: tuple[int, int], max_width: int,
              rgb: tuple[int, int, int] = (255, 255, 255), scale: float = FONT_SCALE) -> int:
        """Text at org (its baseline's left end), shrunk (down to 0.35) and then cut with '...' to fit
        max_width pixels; returns the width drawn."""
        cv2 = self.cv2
        font = cv2.FONT_HERSHEY_SIMPLEX

        def width(t: str, s: float) -> int:
            return cv2.getTextSize(t, font, s, 1)[0][0]
        while scale > 0.35 and width(text, scale) > max_width:
            scale -= 0.05
        while len(text) > 4 and width(text, scale) > max_width:
            text = text[:-4] + "..."
        cv2.putText(img, text, org, font, scale, rgb, 1, cv2.LINE_AA)
        return width(text, scale)

    def _legend(self, width: int, bar: tuple[float, int] | None) -> np.ndarray:
        """The key below the panels: a swatch per colour, the scale bar (metres, pixels: every panel
        has the same scale) and LEGEND_NOTE, wrapped to `width`."""
        cv2 = self.cv2

        def text_w(t: str) -> int:
            return cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)[0][0]
        items: list[tuple[str, Any]] = [(name, COLOURS[level]) for name, level in LEGEND]
        if bar is not None:
            items.append((f"{bar[0]:g} m", bar[1]))
        items.append((LEGEND_NOTE, None))
        placed, x, row = [], 8, 0
        for name, mark in items:
            w = text_w(name) + (20 if isinstance(mark, tuple) else mark + 8 if isinstance(mark, int) else 0) + 14
            if x + w > width and x > 8:
                x, row = 8, row + 1
            placed.append((x, row, name, mark))
            x += w
        img = np.full((LEGEND_ROW * (row + 1) + 6, width, 3), 32, np.uint8)
        for x, r, name, mark in placed:
            y = 4 + r * LEGEND_ROW
            if isinstance(mark, tuple):  # a colour's swatch
                cv2.rectangle(img, (x, y + 4), (x + 13, y + 17), mark, -1)
                cv2.rectangle(img, (x, y + 4), (x + 13, y + 17), (160, 160, 160), 1)
                x += 20
            elif isinstance(mark, int):  # the scale bar: `mark` pixels of white, ticks at both ends
                yb = y + 11
                cv2.rectangle(img, (x, yb - 1), (x + mark - 1, yb), (255, 255, 255), -1)  # exactly `mark` wide
                cv2.line(img, (x, yb - 5), (x, yb + 5), (255, 255, 255), 1)
                cv2.line(img, (x + mark - 1, yb - 5), (x + mark - 1, yb + 5), (255, 255, 255), 1)
                x += mark + 8
            self._text(img, name, (x, y + 16), width - x - 4, (220, 220, 220), 0.45)
        return img

    def _compose(self, net: Any, info: dict[str, Any]) -> np.ndarray:
        """One video frame: a header, every shown signal's frame (coloured copy, enlarged) under a caption
        with its id, green and queue, and the key (colours, scale bar)."""
        cv2 = self.cv2
        n = min(net.n_agents, self.max_signals)
        cols = math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        frames = [np.asarray(net.render(k)) for k in range(n)]
        size = max(max(f.shape[0], f.shape[1]) for f in frames)
        f = upscale_factor(size, cols)
        tile = size * f
        width = max(cols * tile, 2)
        fov = getattr(getattr(net, "cfg", None), "fov_m", None)
        bar = None
        if fov:
            metres = scale_bar_m(float(fov))
            bar = (metres, int(round(metres * tile / (2.0 * float(fov)))))  # the frame spans 2 x fov metres
        legend = self._legend(width, bar)
        h, w = HEADER + rows * (tile + CAPTION) + legend.shape[0], width
        h, w = h + h % 2, w + w % 2  # the video encoders want even sizes
        img = np.full((h, w, 3), 32, np.uint8)
        queue = np.asarray(info.get("queue", np.zeros(n)))
        green = np.asarray(info.get("green", np.zeros(n, np.int64)))
        shown = "" if net.n_agents <= n else f"   (first {n} of {net.n_agents} signals)"
        t = float(info.get("sim_time", 0.0))
        begin = float(getattr(net, "begin", 0.0) or 0.0)
        when = f"t = {t:.0f} s" + (f" ({clock(t)}, {t - begin:.0f} s into the episode)" if begin else "")
        header = f"{self.controller}   {when}   queue {int(queue.sum())} veh (all signals){shown}"
        self._text(img, header, (8, HEADER - 10), w - 16)
        for pos, k in enumerate(tile_order(net, n, cols)):
            r, c = divmod(pos, cols)
            y, x = HEADER + r * (tile + CAPTION), c * tile
            frame = frames[k]
            big = cv2.resize(colour(frame), (frame.shape[1] * f, frame.shape[0] * f), interpolation=cv2.INTER_NEAREST)
            img[y:y + big.shape[0], x:x + big.shape[1]] = big[:tile, :tile]
            cv2.rectangle(img, (x, y), (x + tile - 1, y + tile - 1), (70, 70, 70), 1)
            try:
                greens = int(net.signals[k].n_greens)
            except (AttributeError, IndexError, TypeError):
                greens = 0
            g = f"{int(green[k])}" if k < len(green) else "?"
            g += f" (of 0..{greens - 1})" if greens > 1 else ""
            q = int(queue[k]) if k < len(queue) else 0
            caption = f"{net.agents[k]}   green {g}   queue {q} veh"
            self._text(img, caption, (x + 6, y + tile + CAPTION - 8), tile - 12, (230, 230, 120))
        top = HEADER + rows * (tile + CAPTION)
        img[top:top + legend.shape[0], :legend.shape[1]] = legend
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
