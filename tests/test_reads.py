"""A decision's vehicles counted (env/reads.py) from made-up subscription results, without a
simulation: counts, halting at the decision and delay per lane and agent, progress across the stop
line (max_red by lane), and the first signal on a pending vehicle's route."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.sumo  # reads.py reads libsumo's constants (nothing here starts SUMO)

LANES = ["AB_0", "Be_0", "wA_0", "wA_1"]  # the lane table: A's incoming wA_*, B's incoming AB_0
INDEX = {l: i for i, l in enumerate(LANES)}
OWNER = np.array([1, -1, 0, 0])
EDGE = np.array([0, 1, 2, 2])  # wA_0 and wA_1 are one road


def vehicle(lane: str, speed: float, waiting: float) -> dict:
    from libsumo import constants as tc
    return {tc.VAR_LANE_ID: lane, tc.VAR_SPEED: speed, tc.VAR_ACCUMULATED_WAITING_TIME: waiting}


def test_vehicles_are_counted_per_lane_and_their_waiting_per_agent():
    from dist_tlc.env.reads import count_vehicles
    vs = [vehicle("wA_0", 0.0, 12.0), vehicle("wA_0", 0.09, 3.0), vehicle("wA_1", 5.0, 1.5),
          vehicle("AB_0", 0.1, 4.0), vehicle("Be_0", 0.0, 9.0), vehicle(":A_0_0", 0.0, 7.0)]
    read = count_vehicles(vs, INDEX, OWNER, 2)
    assert read.counts.tolist() == [1, 1, 2, 1], "a vehicle inside the junction is on no lane of the table"
    assert read.halting.tolist() == [0, 1, 2, 0], "slower than 0.1 m/s halts; 0.1 itself does not"
    assert read.delay.tolist() == [12.0 + 3.0 + 1.5, 4.0], "only incoming lanes: Be_0 is B's way out"
    assert read.lane.tolist() == [2, 2, 3, 0, 1, -1] and read.owner.tolist() == [0, 0, 0, 1, -1, -1]
    assert read.mine.tolist() == [True, True, True, True, False, False]


def test_no_vehicles_are_zeros_of_the_right_shapes():
    from dist_tlc.env.reads import count_vehicles
    read = count_vehicles([], INDEX, OWNER, 2)
    assert read.counts.tolist() == read.halting.tolist() == [0, 0, 0, 0] and read.delay.tolist() == [0, 0]
    assert read.lane.shape == read.owner.shape == read.mine.shape == (0,)


def test_a_lane_made_progress_when_a_vehicle_left_its_road_not_when_it_changed_lanes():
    from dist_tlc.env.reads import progress
    before = {"a": 2, "b": 3, "c": 2, "d": 0}  # a, c on wA_0, b on wA_1, d on AB_0
    # a changed to wA_1 (same road), b is inside the junction, c stays, d is gone
    moved, now = progress(before, ["a", "b", "c", "e"], np.array([3, -1, 2, 0]),
                          np.array([True, False, True, True]), EDGE)
    assert moved.tolist() == [True, False, False, True], "AB_0 (d gone) and wA_1 (b crossed); not wA_0"
    assert now == {"a": 3, "c": 2, "e": 0}
    first, _ = progress({}, ["a"], np.array([2]), np.array([True]), EDGE)
    assert not first.any(), "nothing to compare with at the first read"


def test_the_first_signal_on_a_route_and_the_router_for_one_not_routed_yet():
    from dist_tlc.env.reads import first_signal
    owner = {"wA": 0, "AB": 1}
    asked = []

    def router(a, b):
        asked.append((a, b))
        return {("in", "out"): ["in", "wA", "AB", "out"]}.get((a, b))
    assert first_signal(["x", "AB", "wA"], owner, router) == 1 and asked == [], "the first on the way wins"
    assert first_signal(["in", "out"], owner, router) == 0 and asked == [("in", "out")]
    assert first_signal(["far", "away"], owner, router) == -1, "no way: no signal"
    assert first_signal(["x"], owner, router) == -1 and len(asked) == 2, "a one-edge route is routed already"
