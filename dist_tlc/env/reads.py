"""What the env makes of the vehicles SUMO reports at a decision, as arrays over the lane table and
the agents: pure functions of the subscription's results (dicts of libsumo's variable ids), so
that each can be checked on made-up reads. NetworkEnv subscribes and calls SUMO; these count.

Halting here is *halting at the decision* (a vehicle slower than HALTING_SPEED in this read). The
other measure, *halting each second*, is SUMO's own count from the per-second edge and lane
subscriptions (measurements.py, Measurements.read_lanes); the two are kept apart (issue 26).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from libsumo import constants as tc

HALTING_SPEED = 0.1  # m/s: SUMO's halting threshold (SUMO_const_haltingSpeed), for halting at the decision


@dataclass
class DecisionRead:
    """A decision's vehicles counted per lane of the table and per agent."""

    counts: np.ndarray  # per lane: vehicles on it
    halting: np.ndarray  # per lane: halting at the decision
    delay: np.ndarray  # per agent: D_t, the accumulated waiting seconds of the vehicles on its incoming lanes
    lane: np.ndarray  # per vehicle: its row of the lane table (-1: on none of the table's lanes)
    owner: np.ndarray  # per vehicle: the agent whose incoming lane it is on (-1: none)

    @property
    def mine(self) -> np.ndarray:
        """Per vehicle: on an agent's incoming lane."""
        return self.owner >= 0


def count_vehicles(vs: Sequence[dict], lane_index: dict[str, int], lane_owner: np.ndarray,
                   n_agents: int) -> DecisionRead:
    """The vehicles `vs` (SUMO's order) of one read, counted: vehicles and halting ones per lane, and
    each agent's delay. bincount adds in the vehicles' order, so a sum is the same float however
    many agents there are."""
    L = len(lane_owner)
    if not vs:
        return DecisionRead(np.zeros(L), np.zeros(L), np.zeros(n_agents), np.zeros(0, np.int64),
                            np.zeros(0, np.int64))
    lane = np.array([lane_index.get(v[tc.VAR_LANE_ID], -1) for v in vs], np.int64)
    known = lane >= 0
    counts = np.bincount(lane[known], minlength=L).astype(np.float64)
    owner = np.where(known, lane_owner[np.maximum(lane, 0)], -1)
    mine = owner >= 0
    # halting at the decision: slower than SUMO's threshold at this read (not SUMO's count)
    halted = np.array([v[tc.VAR_SPEED] < HALTING_SPEED for v in vs], np.float64)
    halting = np.bincount(lane[known], weights=halted[known], minlength=L)
    waiting = np.array([v[tc.VAR_ACCUMULATED_WAITING_TIME] for v in vs], np.float64)
    delay = np.bincount(owner[mine], weights=waiting[mine], minlength=n_agents)
    return DecisionRead(counts, halting, delay, lane, owner)


def progress(before: dict[str, int], ids: Sequence[str], lane: np.ndarray, on_incoming: np.ndarray,
             lane_edge: np.ndarray) -> tuple[np.ndarray, dict[str, int]]:
    """Which incoming lanes a vehicle has left across the stop line since the last read (max_red
    by lane): one that was on the lane then (`before`: vehicle -> its lane's row) and is now on
    another road, inside the junction (an internal lane) or gone. A lane change to a lane of the
    same road is no progress. Returns (moved per lane, the vehicles on incoming lanes now)."""
    moved = np.zeros(len(lane_edge), bool)
    if before:
        now = dict(zip(ids, lane.tolist()))
        for vid, was in before.items():
            at = now.get(vid, -1)
            if at < 0 or lane_edge[at] != lane_edge[was]:
                moved[was] = True
    return moved, {ids[i]: int(lane[i]) for i in np.flatnonzero(on_incoming)}


def first_signal(route: Sequence[str], edge_owner: dict[str, int],
                 find_route: Callable[[str, str], Sequence[str] | None]) -> int:
    """The first controlled signal on a route (-1: none): the one whose incoming road comes first.
    A <trip>/<flow from= to=> waiting to be inserted may not be routed yet (its route is just its two
    ends): then `find_route(from, to)` (SUMO's own router; None: no way) gives the way it would take now."""
    k = next((edge_owner[e] for e in route if e in edge_owner), -1)
    if k < 0 and len(route) >= 2:
        found = find_route(route[0], route[-1])
        if found is None:
            return -1
        k = next((edge_owner[e] for e in found if e in edge_owner), -1)
    return k
