"""What a network's controlled signals are, as the env reads it once: a `TrafficLight` each (an agent)
and the tables over their lanes that make every per-agent sum one matrix product (`Topology`).

Pure numpy over the signals' lanes and links: the env fills the signals from SUMO
(NetworkEnv._read_static), everything here follows from them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np

if TYPE_CHECKING:  # the camera needs cv2, which nothing here uses
    from ..camera import Camera
    from .phases import PhaseMachine


@dataclass
class TrafficLight:
    """One controlled signal as the env holds it (an agent; SUMO's traffic light `tls_id`): its greens,
    lanes, phase machine and camera. Built once per network (NetworkEnv._read_static)."""

    tls_id: str
    greens: list[str]
    junctions: list[str]
    center: tuple[float, float]
    link_in: list[str]  # per link index: its first link's incoming lane ('' for an unused index)
    link_out: list[str]
    incoming: list[str]  # sorted distinct incoming lanes
    outgoing: list[str]
    phase: PhaseMachine
    camera: Camera | None = None
    neighbours: list[int] = field(default_factory=list)  # agents one edge away
    # per green: which of `incoming` have a green link in it (G x n_in), for the demand of a phase
    green_in: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    # per link index: every (incoming lane, outgoing lane) pair it controls
    moves: list[list[tuple[str, str]]] = field(default_factory=list)
    # the internal lanes of its links, where a turning vehicle waits inside the junction (read by
    # env.clearance_hold; empty without it)
    inside: list[str] = field(default_factory=list)

    @property
    def n_greens(self) -> int:
        return len(self.greens)


def edge_of(lane: str) -> str:
    """The edge of a lane (SUMO lane ids are EDGE_INDEX)."""
    return lane.rsplit("_", 1)[0]


def green_lanes(greens: Sequence[str], incoming: Sequence[str],
                moves: Sequence[Sequence[tuple[str, str]]]) -> np.ndarray:
    """(G x n_in) bool: per green, which incoming lanes have a green link (G or g) in it."""
    return np.array([[any(g[i] in "Gg" and any(a == lane for a, _ in moves[i]) for i in range(len(g)))
                      for lane in incoming] for g in greens], bool).reshape(len(greens), -1)


def link_neighbours(signals: Sequence[TrafficLight]) -> None:
    """Agents are neighbours when an edge leaves one and enters the other (sets each `neighbours`)."""
    ins = [{edge_of(l) for l in s.incoming} for s in signals]
    outs = [{edge_of(l) for l in s.outgoing} for s in signals]
    for i, s in enumerate(signals):
        s.neighbours = [j for j in range(len(signals)) if j != i and (outs[i] & ins[j] or outs[j] & ins[i])]


def pressure_matrix(sig: TrafficLight, index: dict[str, int]) -> np.ndarray:
    """(G x L) weights: a phase's pressure = weights @ vehicle counts, movement by movement.

    A movement is an (incoming lane, outgoing lane) pair; it is served by a phase when one of its
    links shows G or g. Each movement counts once per phase, however many link indices it has,
    and the vehicles of an incoming lane are shared equally among the lane's movements, so a
    lane that feeds two movements is not counted twice (a permissive left and the through)."""
    moves = sorted({m for ms in sig.moves for m in ms})
    per_lane = {a: sum(1 for m in moves if m[0] == a) for a, _ in moves}
    w = np.zeros((sig.n_greens, len(index)))
    for g, state in enumerate(sig.greens):
        served = {m for i, ms in enumerate(sig.moves) if state[i] in "Gg" for m in ms}
        for a, b in served:
            w[g, index[a]] += 1.0 / per_lane[a]
            w[g, index[b]] -= 1.0 / per_lane[a]
    return w


class Topology:
    """The table of every lane an agent reads (`lanes`, sorted) and the matrices over it:
    in_matrix / out_matrix (K x L: an agent's incoming / outgoing lanes), lane_owner (incoming lane
    -> the first agent it enters, where its delay is measured; -1 elsewhere), in_idx (each agent's
    incoming lanes as rows of the table, in its `incoming` order), lane_edge (each lane's edge as a
    number), edge_owner (an incoming road -> its signal), the pressure weights per agent, and the
    units read every second (`units`); the demand and the pressures of the greens from them."""

    def __init__(self, signals: Sequence[TrafficLight], edge_lanes: dict[str, list[str]]):
        """edge_lanes: every normal edge of the network -> its lanes."""
        self.lanes = sorted({l for s in signals for l in (*s.incoming, *s.outgoing)})
        index = self.index = {l: i for i, l in enumerate(self.lanes)}
        L, K = len(self.lanes), len(signals)
        self.in_matrix = np.zeros((K, L))
        self.out_matrix = np.zeros((K, L))
        self.lane_owner = np.full(L, -1, np.int64)
        for k, s in enumerate(signals):
            self.in_matrix[k, [index[l] for l in s.incoming]] = 1.0
            self.out_matrix[k, [index[l] for l in s.outgoing]] = 1.0
            for lane in s.incoming:
                if self.lane_owner[index[lane]] < 0:
                    self.lane_owner[index[lane]] = k
        self.units(K, edge_lanes)
        self.in_idx = [np.array([index[l] for l in s.incoming], np.int64) for s in signals]
        edge_ids: dict[str, int] = {}
        self.lane_edge = np.array([edge_ids.setdefault(edge_of(l), len(edge_ids)) for l in self.lanes], np.int64)
        self.pressure = [pressure_matrix(s, index) for s in signals]
        self.green_in = [s.green_in for s in signals]

    # what baselines read (and the phase requests: demand), per agent and green, padded to n_actions
    def demand(self, halting: np.ndarray, n_actions: int) -> np.ndarray:
        """(K, A) bool: which greens of each agent have a halting vehicle on one of their lanes
        (`halting` per lane of the table)."""
        out = np.zeros((len(self.in_idx), n_actions), bool)
        for k, g in enumerate(self.green_in):
            out[k, : g.shape[0]] = g @ halting[self.in_idx[k]] > 0
        return out

    def pressures(self, counts: np.ndarray, n_actions: int) -> np.ndarray:
        """(K, A): per agent and green, the movement-based pressure (vehicles in - out, `counts` per
        lane of the table); -inf where masked."""
        out = np.full((len(self.pressure), n_actions), -np.inf)
        for k, w in enumerate(self.pressure):
            out[k, : w.shape[0]] = w @ counts
        return out

    def units(self, n_agents: int, edge_lanes: dict[str, list[str]]) -> None:
        """What is read every second: the halting vehicles of each agent's incoming lanes, one value
        per incoming edge whose lanes are all incoming lanes of one agent (unit_edges: a lane's
        halting is then summed by SUMO), else per lane (unit_lanes). unit_matrix (K x units) sums
        them per agent."""
        owner = {l: int(self.lane_owner[i]) for l, i in self.index.items() if self.lane_owner[i] >= 0}
        self.edge_owner = {edge_of(lane): k for lane, k in owner.items()}  # an incoming road's signal
        by_edge: dict[str, list[str]] = {}
        for lane in owner:
            by_edge.setdefault(edge_of(lane), []).append(lane)
        self.unit_edges: list[str] = []
        self.unit_lanes: list[str] = []
        for edge, lanes in sorted(by_edge.items()):
            whole = edge in edge_lanes and sorted(edge_lanes[edge]) == sorted(lanes)
            if whole and len({owner[l] for l in lanes}) == 1:
                self.unit_edges.append(edge)
            else:
                self.unit_lanes += sorted(lanes)
        units = [edge_lanes[e][0] for e in self.unit_edges] + self.unit_lanes  # a lane stands for its owner
        self.unit_matrix = np.zeros((n_agents, len(units)))
        for u, lane in enumerate(units):
            self.unit_matrix[owner[lane], u] = 1.0
