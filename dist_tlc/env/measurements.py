"""What a NetworkEnv reads of SUMO while an episode runs: its subscriptions and their reads, each
simulated second and at each decision, and the vehicles waiting to enter the network.

Reads are batched, so the cost per decision does not grow as Python loops over agents x vehicles:
- per simulated second: one `getAllSubscriptionResults()` for every edge and lane any agent needs
  (halting each second: the waiting seconds added, the episode's mean queue), summed per agent
  with one matrix product;
- per decision: one context subscription of every vehicle in the network (position, heading,
  size, lane, accumulated waiting time, time loss, depart delay), active for the last simulated
  second only, from which every agent's delay and camera frame are computed in numpy (reads.py
  counts; frames.py draws).

`Measurements` holds no handle on SUMO: the env passes its own to each call (the handle changes
when an episode loads, and a copy of the env for another process travels without one).
"""
from __future__ import annotations

import itertools
from typing import Any, Sequence

import numpy as np

from libsumo import constants as tc

from .frames import Geometry
from .reads import count_vehicles, first_signal, progress
from .session import TRACI_ERRORS
from .topology import Topology

# vehicle variables read at each decision: SUMO evaluates and converts each one for every vehicle,
# so only what is needed: lane and waiting time always (delay, counts), the picture's for frames,
# time loss and depart delay at the episode's last decision (its metrics)
VEH_BASE = [tc.VAR_LANE_ID, tc.VAR_ACCUMULATED_WAITING_TIME, tc.VAR_SPEED]
VEH_PICTURE = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH]
VEH_END = [tc.VAR_TIMELOSS, tc.VAR_DEPART_DELAY]
# Two measures of halting, kept apart (issue 26 compares them before any is changed):
# - halting each second (halting_each_second): SUMO's own count, HALT, read from the edge and lane
#   subscriptions every simulated second; the waiting seconds added (wait_added, its reward) and the
#   episode's mean queue and delay per vehicle;
# - halting at the decision (halting_at_decision): the vehicles of the decision's context read whose
#   speed is below reads.HALTING_SPEED, per lane (reads.count_vehicles); info's queue, the queue
#   reward, observations, demand (phase requests, baselines) and max_red by lane.
HALT = tc.LAST_STEP_VEHICLE_HALTING_NUMBER  # halting each second, per edge where it can be (Topology.units)


class Measurements:
    """The subscriptions of one env and what its reads hold now: per lane of the topology's table
    `counts` and `halting_at_decision`, per agent `delay`, the decision's vehicles (`veh`, `veh_ids`,
    and their `geometry` when frames need it), and for max_red by lane which lanes lost a vehicle
    across the stop line (`lane_moved`)."""

    def __init__(self, sumo: Any, topo: Topology, lane_shapes: dict[str, np.ndarray], junctions: Sequence[str],
                 delta_t: int, picture: bool, lane_rule: bool):
        """junctions: the controlled signals' (one of them centres the context subscription);
        picture: read the vehicles' geometry with each decision (a camera observation; else set
        once render() asked); lane_rule: track each vehicle's incoming lane (max_red by lane)."""
        self.topo = topo
        self.n_agents = topo.in_matrix.shape[0]
        self.halting_each_second = np.zeros((delta_t, topo.unit_matrix.shape[1]))  # a row per second
        # max_red by lane needs, per decision, which incoming lanes a vehicle has left (PhaseMachine)
        self.lane_rule = lane_rule
        self.on_incoming: dict[str, int] = {}  # vehicle -> the incoming lane it was on at the last read
        self.lane_moved = np.zeros(len(topo.lanes), bool)
        # one vehicle context subscription covers the whole network: centred on the junction nearest
        # the middle of the lanes' bounding box, reaching every lane end
        pts = np.concatenate(list(lane_shapes.values()))
        mid = (pts.min(axis=0) + pts.max(axis=0)) / 2
        self.ctx_junction = min(junctions,
                                key=lambda j: float(np.hypot(*(np.array(sumo.junction.getPosition(j)) - mid))))
        c = np.array(sumo.junction.getPosition(self.ctx_junction))
        self.radius = float(np.hypot(*(pts - c).T).max() + 10.0)
        self.picture = picture

    def reset(self) -> None:
        """A new episode: nothing read yet, no vehicle seen, none pending."""
        self.halting_at_decision = np.zeros(len(self.topo.lanes))
        self.counts = np.zeros(len(self.topo.lanes))
        self.on_incoming = {}
        self.pending_signal: dict[str, int] = {}  # pending vehicle -> first signal on its route (-1: none)

    def subscribe(self, sumo: Any) -> None:
        """The episode's subscriptions: the vehicles for the first second, the units every second."""
        self.subscribe_vehicles(sumo, final=False)
        for edge in self.topo.unit_edges:
            sumo.edge.subscribe(edge, [HALT])
        for lane in self.topo.unit_lanes:
            sumo.lane.subscribe(lane, [HALT])

    def subscribe_vehicles(self, sumo: Any, final: bool) -> None:
        """Every vehicle in the network, for the coming simulated second only: SUMO evaluates a context
        subscription every step it is active, and we read it once per decision."""
        now = sumo.simulation.getTime()
        wanted = VEH_BASE + (VEH_PICTURE if self.picture else []) + (VEH_END if final else [])
        sumo.junction.subscribeContext(self.ctx_junction, tc.CMD_GET_VEHICLE_VARIABLE, self.radius, wanted,
                                       now, now + 1)

    def read_lanes(self, sumo: Any, second: int = 0) -> None:
        """Halting each second: SUMO's halting count per unit now, into row `second`, from one read per
        kind of unit."""
        halting = self.halting_each_second[second]
        u = 0
        for names, domain in ((self.topo.unit_edges, sumo.edge), (self.topo.unit_lanes, sumo.lane)):
            if names:
                res = domain.getAllSubscriptionResults()
                for name in names:
                    v = res.get(name)
                    if v:
                        halting[u] = v[HALT]
                    u += 1

    def wait_added(self, seconds: int) -> np.ndarray:
        """Per agent: every halting vehicle waits one more second, the step's queue second by second."""
        return (self.halting_each_second[:seconds] @ self.topo.unit_matrix.T).sum(axis=0)  # halting each second

    def read_vehicles(self, sumo: Any, seen: set[tuple[int, str]]) -> None:
        """The vehicles of the last context subscription as arrays (one pass over SUMO's results),
        and from them each lane's vehicle count and each agent's delay D_t (the accumulated waiting
        seconds of the vehicles on its incoming lanes); `seen` gets which vehicles each agent saw
        (its metrics' delay per vehicle)."""
        vehicles = sumo.junction.getContextSubscriptionResults(self.ctx_junction)
        vs = list(vehicles.values())
        self.veh = vs
        self.veh_ids = list(vehicles)
        self.geometry: Geometry | None = Geometry.of(vs) if self.picture else None
        read = count_vehicles(vs, self.topo.index, self.topo.lane_owner, self.n_agents)  # reads.py
        self.counts, self.delay = read.counts, read.delay
        self.halting_at_decision = read.halting  # halting at the decision
        mine = read.mine
        seen.update(zip(read.owner[mine].tolist(), itertools.compress(self.veh_ids, mine)))
        if self.lane_rule:
            self.track_progress(read.lane, mine)

    def track_progress(self, lane: np.ndarray, on_incoming: np.ndarray) -> None:
        """Which incoming lanes a vehicle has left across the stop line since the last read (max_red
        by lane; reads.progress)."""
        self.lane_moved, self.on_incoming = progress(self.on_incoming, self.veh_ids, lane, on_incoming,
                                                     self.topo.lane_edge)

    def read_geometry_now(self, sumo: Any) -> Geometry:
        """The geometry of the last read's vehicles, one call each (render() of an env whose
        observation has no frames; from the next decision on it comes with the read)."""
        self.geometry = Geometry.read(sumo.vehicle, self.veh_ids)
        self.picture = True
        return self.geometry

    def pending_per_agent(self, sumo: Any) -> np.ndarray:
        """Vehicles due to depart that SUMO could not insert, each charged to the first controlled
        signal on its route: the one whose incoming road it would reach first, however many roads
        (and uncontrolled junctions) lie between its entry and that signal. A vehicle whose route
        meets no controlled signal is charged to none. Routes are read once per vehicle."""
        out = np.zeros(self.n_agents)
        first = self.pending_signal
        for vid in sumo.simulation.getPendingVehicles():
            k = first.get(vid)
            if k is None:
                k = first[vid] = self.first_signal(sumo, sumo.vehicle.getRoute(vid))
            if k >= 0:
                out[k] += 1
        return out

    def first_signal(self, sumo: Any, route: tuple[str, ...]) -> int:
        """The first controlled signal on a route (-1: none; reads.first_signal), SUMO's router asked
        for the way of a vehicle not routed yet."""
        def find_route(start: str, to: str) -> Any:
            try:
                return sumo.simulation.findRoute(start, to).edges
            except TRACI_ERRORS:
                return None
        return first_signal(route, self.topo.edge_owner, find_route)
