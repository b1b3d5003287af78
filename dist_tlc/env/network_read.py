"""What a NetworkEnv reads of its network from SUMO once, when it is made: every lane's shape, width
and edge (`read_lanes`), and each controlled signal as a `TrafficLight` with its phase machine, its
links and the lanes they join (`read_signals`). topology.py makes the tables over them.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ..config import EnvConfig
from .phases import PhaseMachine, green_phases, select_greens
from .topology import TrafficLight, green_lanes


def read_lanes(sumo: Any) -> tuple[dict[str, np.ndarray], dict[str, float], dict[str, list[str]]]:
    """Every lane's shape and width, and each normal edge's lanes (internal ones start with ':')."""
    shapes = {lane: np.array(sumo.lane.getShape(lane), np.float64) for lane in sumo.lane.getIDList()}
    widths = {lane: sumo.lane.getWidth(lane) for lane in shapes}
    edge_lanes: dict[str, list[str]] = {}
    for lane in shapes:
        if not lane.startswith(":"):
            edge_lanes.setdefault(sumo.lane.getEdgeID(lane), []).append(lane)
    return shapes, widths, edge_lanes


def controlled_junctions(sumo: Any, tls: str, link_in: list[str]) -> list[str]:
    """The junctions a signal controls: libsumo lists them; TraCI has no such call, so there they
    are the junctions its controlled lanes lead into (the same set; callers do not rely on order)."""
    if hasattr(sumo.trafficlight, "getControlledJunctions"):
        return list(sumo.trafficlight.getControlledJunctions(tls))
    return sorted({sumo.edge.getToJunction(sumo.lane.getEdgeID(lane)) for lane in link_in if lane})


def read_signals(sumo: Any, tls_ids: Sequence[str], cfg: EnvConfig,
                 camera: Callable[[TrafficLight], Any] | None = None) -> list[TrafficLight]:
    """Each signal of `tls_ids` as SUMO has it: its first program's greens (those env.greens keeps), its links (and every
    (incoming, outgoing) lane pair each controls), its junctions and their centre, and the lanes
    each green serves; camera: made for each signal as it is read (None: none yet)."""
    signals = []
    for tls in tls_ids:
        logic = sumo.trafficlight.getAllProgramLogics(tls)[0]
        greens = select_greens(green_phases([p.state for p in logic.phases]), cfg.greens)
        links = sumo.trafficlight.getControlledLinks(tls)
        link_in = [ls[0][0] if ls else "" for ls in links]
        link_out = [ls[0][1] if ls else "" for ls in links]
        # every (incoming, outgoing) lane pair a link index controls: an index can hold several
        # (real networks: lanes that share a signal head), and each lane counts
        moves = [[(a, b) for a, b, *_ in ls if a and b] for ls in links]
        junctions = controlled_junctions(sumo, tls, link_in)
        pos = np.array([sumo.junction.getPosition(j) for j in junctions], np.float64)
        sig = TrafficLight(tls, greens, junctions, tuple(pos.mean(axis=0)), link_in, link_out,
                           sorted({a for m in moves for a, _ in m}), sorted({b for m in moves for _, b in m}),
                           PhaseMachine(greens, cfg.yellow_time, cfg.min_green, cfg.max_green,
                                        cfg.max_red, cfg.all_red, cfg.max_red_by, link_in, cfg.clearance_hold))
        sig.moves = moves
        if cfg.clearance_hold:
            sig.inside = inside_lanes(sumo, links)
        sig.green_in = green_lanes(greens, sig.incoming, moves)
        if camera is not None:
            sig.camera = camera(sig)
        signals.append(sig)
    return signals


def inside_lanes(sumo: Any, links: Sequence[Sequence[tuple[str, str, str]]]) -> list[str]:
    """The internal lanes of a signal's links (each link's via lane and the internal lanes after it,
    where a turning vehicle waits inside the junction): what env.clearance_hold watches."""
    todo = [via for ls in links for *_, via in ls if via]
    seen: set[str] = set()
    while todo:
        lane = todo.pop()
        if lane in seen:
            continue
        seen.add(lane)
        todo += [nxt for nxt, *_ in sumo.lane.getLinks(lane) if nxt.startswith(":")]
    return sorted(seen)
