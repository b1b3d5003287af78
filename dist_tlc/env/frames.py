"""What a NetworkEnv's camera frames are made of: each signal's camera (`make_camera`: the lanes within
its view and the junction polygons, as SUMO reports them), and the decision's vehicles as a camera
draws them (`Geometry`: positions, headings and sizes; their rectangles once per decision, shared by
every camera). camera.py draws; this module only gathers what it draws.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from libsumo import constants as tc

from ..camera import Camera, junction_geometry, vehicle_corners
from ..config import EnvConfig
from .topology import TrafficLight

MAX_VEHICLE_M = 30.0  # vehicles whose front is this far outside a frame cannot reach into it


def make_camera(sumo: Any, sig: TrafficLight, lane_shapes: dict[str, np.ndarray], lane_widths: dict[str, float],
                cfg: EnvConfig) -> Camera:
    """The signal's camera: lanes within its view, the junction polygons, a stop bar per link."""
    polys = [np.array(sumo.junction.getShape(j), np.float64).reshape(-1, 2) for j in sig.junctions]
    geometry = junction_geometry(sig.center, sig.incoming, sig.link_in, lane_shapes, lane_widths, polys, cfg.fov_m)
    return Camera(geometry, cfg.fov_m, cfg.frame_size)


class Geometry:
    """The vehicles of one read: where each is, its heading and size (arrays in the read's order)."""

    def __init__(self, x: np.ndarray, y: np.ndarray, angle: np.ndarray, length: np.ndarray, width: np.ndarray):
        self.x, self.y, self.angle, self.length, self.width = x, y, angle, length, width
        self.corners: np.ndarray | None = None  # every vehicle's rectangle, made by the first frame asked

    @classmethod
    def of(cls, vs: Sequence[dict]) -> "Geometry":
        """From the context subscription's values (VEH_PICTURE read with them)."""
        if not vs:
            z = np.zeros(0, np.float64)
            return cls(z, z, z, z, z)
        pos = np.array([v[tc.VAR_POSITION] for v in vs], np.float64)
        return cls(pos[:, 0], pos[:, 1], np.array([v[tc.VAR_ANGLE] for v in vs], np.float64),
                   np.array([v[tc.VAR_LENGTH] for v in vs], np.float64),
                   np.array([v[tc.VAR_WIDTH] for v in vs], np.float64))

    @classmethod
    def read(cls, vehicle: Any, ids: Sequence[str]) -> "Geometry":
        """Read now, one call per vehicle and variable (SUMO's vehicle domain)."""
        pos = np.array([vehicle.getPosition(i) for i in ids], np.float64).reshape(-1, 2)
        return cls(pos[:, 0], pos[:, 1], np.array([vehicle.getAngle(i) for i in ids], np.float64),
                   np.array([vehicle.getLength(i) for i in ids], np.float64),
                   np.array([vehicle.getWidth(i) for i in ids], np.float64))

    def frame(self, camera: Camera, center: tuple[float, float], shown: str, fov_m: float) -> np.ndarray:
        """The camera's frame of the vehicles near `center`, the signal showing `shown`."""
        if self.corners is None:  # once per decision, shared by all cameras
            self.corners = vehicle_corners(self.x, self.y, self.angle, self.length, self.width, camera.inset_m)
        reach = fov_m + MAX_VEHICLE_M
        cx, cy = center
        near = (np.abs(self.x - cx) <= reach) & (np.abs(self.y - cy) <= reach)
        return camera.render_corners(self.corners[near], shown)
