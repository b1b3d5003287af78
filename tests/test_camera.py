"""Camera: hand-made snapshots -> frames, checked pixel by pixel. No SUMO."""
from __future__ import annotations

import numpy as np
import pytest

from dist_tlc.camera import BACKGROUND, ROAD, SIGNAL_LEVEL, VEHICLE, Camera, RoadGeometry, Snapshot, stop_bars_for_lanes
from dist_tlc.config import Config

FOV, SIZE = 100.0, 128  # 0.64 px per metre


def camera(lanes=(), bars=(), fov=FOV, size=SIZE) -> Camera:
    return Camera(RoadGeometry((0.0, 0.0), list(lanes), np.zeros((0, 2)), list(bars)), fov, size)


def car(x: float, y: float, angle: float, length: float = 5.0, width: float = 1.8, state: str = "") -> Snapshot:
    a = lambda v: np.array([v], np.float64)  # noqa: E731
    return Snapshot(a(x), a(y), a(angle), a(length), a(width), state)


def extent(mask: np.ndarray) -> tuple[int, int, float, float]:
    """(rows spanned, cols spanned, centre row, centre col) of the True pixels."""
    rows, cols = np.nonzero(mask)
    assert len(rows), "no pixels"
    return int(np.ptp(rows)) + 1, int(np.ptp(cols)) + 1, rows.mean(), cols.mean()


# The camera overdraws: cv2.fillPoly also fills the pixels its edges pass through, so a vehicle
# comes out about 1 px (up to 1.8 px) longer and wider than its true size. The bound below
# accepts that; test_vehicle_extent_is_true_size_within_one_pixel states the spec and is
OVERDRAW_PX = 2.0


def test_vehicle_north_heading_south_lands_on_its_rows_and_cols():
    cam = camera()
    length = 12.0  # a bus, so that its 1-px rounding is small against its 7.7-px extent
    frame = cam.render(car(20.0, 40.0, 180.0, length=length))  # front at y=40, body towards y=52
    n_rows, n_cols, r, c = extent(frame == VEHICLE)
    ppm = cam.px_per_m
    # centre of the body (20, 46) in pixels: col = (x + fov) * ppm, row = (fov - y) * ppm
    assert abs(c - (20.0 + FOV) * ppm) <= 1.0
    assert abs(r - (FOV - 46.0) * ppm) <= 1.0
    assert r < SIZE / 2, "north of centre is the upper half of the image"
    assert length * ppm - 1.0 <= n_rows <= length * ppm + OVERDRAW_PX
    assert n_rows > n_cols


def sub_pixel_positions(n: int = 40) -> list[tuple[float, float]]:
    """Positions whose fractional pixel offsets cover [0, 1) in both axes."""
    step = 1.0 / (n * 0.64)
    return [(-30.0 + k * step * 1.37, -20.0 + k * step) for k in range(n)]


def test_vehicle_extent_grows_with_its_length():
    cam = camera()
    for length in (5.0, 8.0, 16.5):
        for x, y in sub_pixel_positions():
            n_rows, _, _, _ = extent(cam.render(car(x, y, 0.0, length=length)) == VEHICLE)
            assert length * cam.px_per_m - 1.0 <= n_rows <= length * cam.px_per_m + OVERDRAW_PX, (length, x, y)


def test_vehicle_extent_is_true_size_within_one_pixel():
    cam = camera()
    for angle in (0.0, 90.0):
        for x, y in sub_pixel_positions():
            n_rows, n_cols, _, _ = extent(cam.render(car(x, y, angle, length=12.0)) == VEHICLE)
            along = n_rows if angle == 0.0 else n_cols
            assert abs(along - 12.0 * cam.px_per_m) <= 1.0, (angle, x, y, along)


def test_heading_east_makes_a_wide_vehicle():
    cam = camera()
    n_rows, n_cols, r, c = extent(cam.render(car(50.0, 0.0, 90.0, length=12.0)) == VEHICLE)
    assert n_cols > n_rows
    assert 12.0 * cam.px_per_m - 1.0 <= n_cols <= 12.0 * cam.px_per_m + OVERDRAW_PX
    # heading east, the body lies west of the front bumper: centre at x = 44
    assert abs(c - (44.0 + FOV) * cam.px_per_m) <= 1.0
    assert abs(r - FOV * cam.px_per_m) <= 1.0


def test_signal_bars_take_the_level_of_their_state_char():
    bars = [np.array([[x0, -5.0], [x0 + 6.0, -5.0], [x0 + 6.0, 5.0], [x0, 5.0]]) for x0 in (-40.0, -10.0, 20.0)]
    cam = camera(bars=bars)
    for state in ("Gry", "ryG", "gGr"):
        frame = cam.render(Snapshot.empty(state))
        for bar, ch in zip(bars, state):
            r, c = np.round(cam._to_px(bar.mean(axis=0))).astype(int)[::-1]
            assert frame[r, c] == SIGNAL_LEVEL[ch], (state, ch)
    assert len({SIGNAL_LEVEL[c] for c in "Gyr"} | {VEHICLE, ROAD, BACKGROUND}) == 6, "levels must not collide"


def test_background_unchanged_where_no_vehicle():
    lanes = [(np.array([[-100.0, -1.6], [100.0, -1.6]]), 3.2), (np.array([[1.6, 100.0], [1.6, -100.0]]), 3.2)]
    cam = camera(lanes=lanes)
    before = cam.background.copy()
    assert (before == ROAD).any() and (before == BACKGROUND).any()
    frame = cam.render(car(1.6, 30.0, 180.0))
    vehicle = frame == VEHICLE
    assert vehicle.any()
    np.testing.assert_array_equal(frame[~vehicle], before[~vehicle])
    np.testing.assert_array_equal(cam.background, before)  # render draws on a copy
    np.testing.assert_array_equal(cam.render(Snapshot.empty()), before)


def test_a_car_is_at_least_two_pixels_long_at_the_default_fov():
    env = Config().env
    cam = camera(fov=env.fov_m, size=env.frame_size)
    for angle in (0.0, 90.0, 180.0, 270.0):
        frame = cam.render(car(10.3, -25.7, angle))
        n_rows, n_cols, _, _ = extent(frame == VEHICLE)
        assert max(n_rows, n_cols) >= 2, angle


def test_vehicle_outside_the_view_is_clipped_not_an_error():
    frame = camera().render(car(500.0, 500.0, 45.0))
    assert not (frame == VEHICLE).any()


def test_stop_bars_split_a_lane_with_several_links_side_by_side():
    # a northbound lane ending at y=-10 with 3 links (right, through, left)
    ends = {"S_0": (np.array([0.0, -10.0]), np.array([0.0, 1.0]), 3.0)}
    bars = stop_bars_for_lanes(ends, ["S_0", "S_0", "S_0"])
    centres_x = [b[:, 0].mean() for b in bars]
    assert centres_x[0] > centres_x[1] > centres_x[2], "right turn on the right (east), left turn on the left"
    for b in bars:
        assert b[:, 1].max() == pytest.approx(-10.0) and b[:, 1].min() == pytest.approx(-14.0)


def test_a_signals_geometry_has_the_lanes_in_view_its_junctions_and_a_bar_per_link():
    from dist_tlc.camera import junction_geometry
    shapes = {"in_0": np.array([[-100.0, -1.6], [-10.0, -1.6]]), "out_0": np.array([[10.0, -1.6], [100.0, -1.6]]),
              "far_0": np.array([[400.0, 0.0], [500.0, 0.0]])}
    widths = {"in_0": 3.2, "out_0": 3.2, "far_0": 3.2}
    main, other = np.array([[-10.0, -10], [10, -10], [10, 10], [-10, 10]]), np.array([[30.0, 0], [31, 0], [31, 1]])
    g = junction_geometry((0.0, 0.0), ["in_0"], ["in_0", "", "in_0"], shapes, widths, [main, other], fov_m=100.0)
    assert [w for _, w in g.lanes] == [3.2, 3.2] and all(s is not shapes["far_0"] for s, _ in g.lanes), \
        "a lane 400 m away is out of view (1.5 x fov)"
    assert g.junction_shape is main and len(g.more_junctions) == 1 and g.more_junctions[0] is other
    assert [len(b) for b in g.stop_bars] == [4, 0, 4], "no bar for an unused link index"
    # the two links of in_0 share its stop line side by side, at its end (x = -10), behind it by 4 m
    assert {round(x, 6) for b in g.stop_bars if len(b) for x in b[:, 0]} == {-10.0, -14.0}
    assert g.stop_bars[0][:, 1].max() <= g.stop_bars[2][:, 1].min() + 1e-9
