"""Top-down camera: a snapshot of the junction -> one uint8 gray frame. Pure numpy/cv2.

What the agent sees is what SUMO-GUI would show from above (paper: snapshots of the GUI,
gray-scaled and resized to 128x128): roads, every vehicle as a rectangle of its true length and
width at its true heading, and the signal state drawn as a bar at each stop line. Gray levels
are chosen so that the three things never share a value.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

BACKGROUND, ROAD, VEHICLE = 0, 70, 255
SIGNAL_LEVEL = {"G": 210, "g": 190, "y": 150, "Y": 150, "r": 110, "R": 110, "s": 110, "u": 130, "o": 90, "O": 90}
_SHIFT = 4  # cv2 fixed-point bits: sub-pixel vertex positions keep small cars their true size
_SCALE = 1 << _SHIFT


@dataclass
class RoadGeometry:
    """The static picture: lanes, junction area and stop lines, in SUMO metres."""

    center: tuple[float, float]
    lanes: list[tuple[np.ndarray, float]]  # (polyline (N,2), width) of every lane near the junction
    junction_shape: np.ndarray  # polygon (N,2) of the junction area
    stop_bars: list[np.ndarray] = field(default_factory=list)  # per link index: quad (4,2) at its stop line
    more_junctions: list[np.ndarray] = field(default_factory=list)  # the other junctions of a joined signal


@dataclass
class Snapshot:
    """The moving part of one instant: vehicles and the signal's link states."""

    x: np.ndarray  # front-bumper x of each vehicle (m)
    y: np.ndarray
    angle: np.ndarray  # SUMO heading in degrees: 0 = north, clockwise
    length: np.ndarray
    width: np.ndarray
    signal_state: str = ""  # one character per controlled link (SUMO's RYG string)

    @staticmethod
    def empty(signal_state: str = "") -> "Snapshot":
        z = np.zeros(0, np.float64)
        return Snapshot(z, z, z, z, z, signal_state)


def stop_bars_for_lanes(lane_ends: dict[str, tuple[np.ndarray, np.ndarray, float]],
                        link_lanes: list[str], depth: float = 4.0) -> list[np.ndarray]:
    """One quad per link index across the end of its incoming lane.

    lane_ends: lane id -> (end point, unit direction of travel, lane width). A lane with k links
    gets its stop line split into k side-by-side parts, in link order, so left/through/right
    signals of one lane are all visible. A link index without a lane ('': a program index that no
    connection uses, as in real city nets cut or edited after their programs were written) gets
    no bar (an empty (0, 2) array, which the camera does not draw).
    """
    per_lane: dict[str, list[int]] = {}
    for i, lane in enumerate(link_lanes):
        if lane:
            per_lane.setdefault(lane, []).append(i)
    bars: list[np.ndarray] = [np.zeros((0, 2))] * len(link_lanes)
    for lane, idx in per_lane.items():
        end, d, w = lane_ends[lane]
        left = np.array([-d[1], d[0]])  # left of the direction of travel
        k = len(idx)
        for j, i in enumerate(idx):
            # SUMO numbers a lane's links from the rightmost turn to the leftmost
            a, b = -w / 2 + w * j / k, -w / 2 + w * (j + 1) / k
            p0, p1 = end + left * a, end + left * b
            bars[i] = np.array([p0, p1, p1 - d * depth, p0 - d * depth])
    return bars


def junction_geometry(center: tuple[float, float], incoming: list[str], link_lanes: list[str],
                      lane_shapes: dict[str, np.ndarray], lane_widths: dict[str, float],
                      junction_polygons: list[np.ndarray], fov_m: float) -> RoadGeometry:
    """What one signal's camera draws: every lane with a point within 1.5 x fov_m of `center` (the
    frame's square and a margin), its junctions' polygons (the first is the main one), and a stop
    bar per link index across the end of the link's incoming lane (`link_lanes`, '' where unused)."""
    fov = fov_m * 1.5
    c = np.array(center)
    lanes = [(shape, lane_widths[lane]) for lane, shape in lane_shapes.items()
             if np.any(np.abs(shape - c).max(axis=1) <= fov)]
    ends = {}
    for lane in incoming:
        shape = lane_shapes[lane]
        d = shape[-1] - shape[-2]
        ends[lane] = (shape[-1], d / (np.linalg.norm(d) or 1.0), lane_widths[lane])
    return RoadGeometry(center, lanes, junction_polygons[0], stop_bars_for_lanes(ends, link_lanes),
                        junction_polygons[1:])


class Camera:
    """Renders snapshots of one junction to size x size uint8 frames covering +-fov_m metres."""

    def __init__(self, geometry: RoadGeometry, fov_m: float = 100.0, size: int = 128):
        if fov_m <= 0 or size < 8:
            raise ValueError(f"camera needs fov_m > 0 and size >= 8, got fov_m={fov_m}, size={size}")
        self.geometry, self.fov_m, self.size = geometry, float(fov_m), int(size)
        self.px_per_m = size / (2.0 * fov_m)
        self._origin = np.array([geometry.center[0] - fov_m, geometry.center[1] + fov_m])
        self.background = self._draw_background()
        self._bars = [self._to_fixed(b) for b in geometry.stop_bars]
        self._with_bars: dict[str, np.ndarray] = {}  # signal state -> background with its bars drawn

    def _to_px(self, xy: np.ndarray) -> np.ndarray:
        """SUMO metres (y up) -> float pixel coordinates (row down)."""
        out = np.empty_like(xy, dtype=np.float64)
        out[..., 0] = (xy[..., 0] - self._origin[0]) * self.px_per_m
        out[..., 1] = (self._origin[1] - xy[..., 1]) * self.px_per_m
        return out

    def _to_fixed(self, xy: np.ndarray) -> np.ndarray:
        return np.round(self._to_px(xy) * _SCALE).astype(np.int32)

    def _draw_background(self) -> np.ndarray:
        img = np.full((self.size, self.size), BACKGROUND, np.uint8)
        for line, width in self.geometry.lanes:
            pts = self._to_fixed(np.asarray(line, np.float64)).reshape(-1, 1, 2)
            thickness = max(1, int(round(width * self.px_per_m)))
            cv2.polylines(img, [pts], False, ROAD, thickness=thickness, shift=_SHIFT)
        for shape in (self.geometry.junction_shape, *self.geometry.more_junctions):
            if len(shape) >= 3:
                cv2.fillPoly(img, [self._to_fixed(shape)], ROAD, shift=_SHIFT)
        return img

    @property
    def inset_m(self) -> float:
        """fillPoly also fills every pixel an edge passes through; an inset of half a pixel per side
        makes the drawn extent of a vehicle match its true size."""
        return 0.5 / self.px_per_m

    def vehicle_corners(self, snap: Snapshot, inset_m: float = 0.0) -> np.ndarray:
        """(n, 4, 2) corners in metres of each vehicle's rectangle, shrunk by inset_m on every side."""
        return vehicle_corners(snap.x, snap.y, snap.angle, snap.length, snap.width, inset_m)

    def _background_for(self, signal_state: str) -> np.ndarray:
        """The static picture with the stop bars of one signal state (a signal shows a handful of
        states, its greens and yellows, so each is drawn once)."""
        img = self._with_bars.get(signal_state)
        if img is None:
            img = self.background.copy()
            if signal_state and self._bars:
                by_level: dict[int, list[np.ndarray]] = {}
                for bar, c in zip(self._bars, signal_state):
                    if len(bar):  # a link index no connection uses has no bar
                        by_level.setdefault(SIGNAL_LEVEL.get(c, 110), []).append(bar)
                for level, polys in by_level.items():
                    cv2.fillPoly(img, polys, level, shift=_SHIFT)
            if len(self._with_bars) < 64:  # states shown under SUMO's own programs are few too
                self._with_bars[signal_state] = img
        return img

    def render(self, snap: Snapshot) -> np.ndarray:
        corners = self.vehicle_corners(snap, self.inset_m) if len(snap.x) else np.zeros((0, 4, 2))
        return self.render_corners(corners, snap.signal_state)

    def render_corners(self, corners_m: np.ndarray, signal_state: str = "") -> np.ndarray:
        """The frame for vehicles given as (n, 4, 2) corners in metres (already inset by `inset_m`):
        several cameras can share one `vehicle_corners` of every vehicle in a network."""
        img = self._background_for(signal_state).copy()
        if len(corners_m):
            cv2.fillPoly(img, list(self._to_fixed(corners_m)), VEHICLE, shift=_SHIFT)
        return img


def vehicle_corners(x: np.ndarray, y: np.ndarray, angle: np.ndarray, length: np.ndarray, width: np.ndarray,
                    inset_m: float = 0.0) -> np.ndarray:
    """(n, 4, 2) corners in metres of each vehicle's rectangle (front bumper at (x, y), SUMO heading
    `angle`), shrunk by inset_m on every side: front-left, front-right, back-right, back-left, where
    front = position - heading x inset, back = front - heading x length, +-normal x half width."""
    theta = np.deg2rad(angle)
    hx, hy = np.sin(theta), np.cos(theta)  # unit vector of travel
    nx, ny = np.cos(theta), -np.sin(theta)  # to the vehicle's right
    length = np.maximum(length - 2 * inset_m, 0.0)
    half = np.maximum(width / 2.0 - inset_m, 0.0)
    fx, fy = x - hx * inset_m, y - hy * inset_m
    bx, by = fx - hx * length, fy - hy * length
    wx, wy = nx * half, ny * half
    out = np.empty((len(fx), 4, 2))
    out[:, 0, 0], out[:, 0, 1] = fx - wx, fy - wy
    out[:, 1, 0], out[:, 1, 1] = fx + wx, fy + wy
    out[:, 2, 0], out[:, 2, 1] = bx + wx, by + wy
    out[:, 3, 0], out[:, 3, 1] = bx - wx, by - wy
    return out
