"""The tables over a network's lanes (env/topology.py) from hand-made signals, without SUMO: two
signals in a row, A feeding B, A's inner west lane shared by a through and a left movement, and a
road into B with a lane no signal controls (its halting is then read lane by lane)."""
from __future__ import annotations

import numpy as np

from dist_tlc.env.topology import Topology, TrafficLight, green_lanes, link_neighbours

EDGE_LANES = {"wA": ["wA_0", "wA_1"], "sA": ["sA_0"], "AB": ["AB_0"], "An": ["An_0"], "nB": ["nB_0", "nB_1"],
              "Be": ["Be_0"]}


def signals() -> list[TrafficLight]:
    a_moves = [[("wA_0", "AB_0")], [("wA_1", "AB_0"), ("wA_1", "An_0")], [("sA_0", "AB_0")]]
    b_moves = [[("AB_0", "Be_0")], [("nB_0", "Be_0")]]
    out = []
    for tls, greens, moves in (("A", ["GGr", "rrG"], a_moves), ("B", ["Gr", "rG"], b_moves)):
        s = TrafficLight(tls, greens, [tls], (0.0, 0.0), [m[0][0] for m in moves], [m[0][1] for m in moves],
                   sorted({a for m in moves for a, _ in m}), sorted({b for m in moves for _, b in m}), phase=None)
        s.moves = moves
        out.append(s)
    return out


def test_each_agents_lanes_are_rows_of_one_table():
    t = Topology(signals(), EDGE_LANES)
    assert t.lanes == ["AB_0", "An_0", "Be_0", "nB_0", "sA_0", "wA_0", "wA_1"]
    assert t.in_matrix.tolist() == [[0, 0, 0, 0, 1, 1, 1], [1, 0, 0, 1, 0, 0, 0]]
    assert t.out_matrix.tolist() == [[1, 1, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0, 0]]
    assert t.lane_owner.tolist() == [1, -1, -1, 1, 0, 0, 0], "an incoming lane belongs to the signal it enters"
    assert [i.tolist() for i in t.in_idx] == [[4, 5, 6], [0, 3]]
    assert t.lane_edge.tolist() == [0, 1, 2, 3, 4, 5, 5]
    assert t.edge_owner == {"AB": 1, "nB": 1, "sA": 0, "wA": 0}


def test_whole_incoming_roads_are_read_as_one_unit_and_the_rest_lane_by_lane():
    t = Topology(signals(), EDGE_LANES)
    assert t.unit_edges == ["AB", "sA", "wA"] and t.unit_lanes == ["nB_0"], "nB_1 is no signal's lane"
    assert t.unit_matrix.tolist() == [[0, 1, 1, 0], [1, 0, 0, 1]]


def test_a_shared_lane_counts_once_in_a_phases_pressure():
    t = Topology(signals(), EDGE_LANES)
    a, b = t.pressure
    # A's west green: wA_0 -> AB_0, and wA_1 split half to AB_0, half to An_0
    assert a.tolist() == [[-1.5, -0.5, 0, 0, 0, 1, 1], [-1, 0, 0, 0, 1, 0, 0]]
    assert b.tolist() == [[1, 0, -1, 0, 0, 0, 0], [0, 0, -1, 1, 0, 0, 0]]
    counts = np.array([2.0, 0, 0, 0, 0, 3, 4])
    assert (a @ counts).tolist() == [3 + 4 - 1.5 * 2, 0 - 2.0], "in (each lane once) minus out"


def test_greens_serve_their_lanes_and_signals_one_road_apart_are_neighbours():
    a, b = signals()
    assert green_lanes(a.greens, a.incoming, a.moves).tolist() == [[False, True, True], [True, False, False]]
    assert green_lanes(b.greens, b.incoming, b.moves).tolist() == [[True, False], [False, True]]
    sigs = signals()
    link_neighbours(sigs)
    assert [s.neighbours for s in sigs] == [[1], [0]]
    alone = signals()[:1]
    link_neighbours(alone)
    assert alone[0].neighbours == []


def test_the_demand_and_pressures_of_each_green_padded_to_the_action_count():
    sigs = signals()
    for s in sigs:
        s.green_in = green_lanes(s.greens, s.incoming, s.moves)
    t = Topology(sigs, EDGE_LANES)
    halting = np.zeros(len(t.lanes))
    halting[t.index["sA_0"]] = 2  # waiting for A's south green
    assert t.demand(halting, 3).tolist() == [[False, True, False], [False, False, False]]
    halting[t.index["AB_0"]] = 1
    assert t.demand(halting, 3).tolist() == [[False, True, False], [True, False, False]]
    counts = np.array([2.0, 0, 1, 0, 0, 3, 4])
    p = t.pressures(counts, 3)
    assert p[0].tolist() == [4.0, -2.0, -np.inf] and p[1].tolist() == [2.0 - 1, -1.0, -np.inf]
