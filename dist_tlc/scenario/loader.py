"""Resolve a scenario config into SUMO files, checking a user's network before SUMO sees it.

A user's files are parsed with the standard library so that a missing file, malformed XML, a
network without a traffic light, routes over edges the network does not have, or trips that
cannot be routed for their vehicle class (a network in parts that no road joins, a lane that
forbids the class) is one `ScenarioError` naming the file, not a SUMO traceback from inside a
worker process ("Vehicle '0' has no valid route" at reset, or an episode cut at the departure).
"""
from __future__ import annotations

import hashlib
import logging
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from ..config import ScenarioConfig
from . import paper
from .signals import green_phases

LOG = logging.getLogger("dist_tlc.scenario")


class ScenarioError(ValueError):
    """A scenario file is missing, malformed, or does not fit the network."""


@dataclass
class Scenario:
    """The files of one scenario. For the paper scenario the routes are drawn per episode seed."""

    net_file: Path
    tls_ids: list[str]  # the signals to control (agents), sorted; the others keep their programs
    route_files: list[Path] = field(default_factory=list)  # fixed routes (user scenarios)
    generated: ScenarioConfig | None = None  # set for the paper scenario: routes come from a seed
    extra_args: list[str] = field(default_factory=list)
    begin: float = 0.0  # an episode simulates [begin, end) seconds of the day
    end: float = 1000.0

    @property
    def tls_id(self) -> str:
        """The first controlled signal (the only one in a single-signal scenario)."""
        return self.tls_ids[0]

    def routes_for_seed(self, seed: int, workdir: Path) -> list[Path]:
        if self.generated is None:
            return list(self.route_files)
        g = self.generated
        out = workdir / f"paper_seed{seed}.rou.xml"
        return [paper.write_paper_routes(out, seed, g.episode_seconds, g.arrival_rate, g.demand)]


def load_scenario(cfg: ScenarioConfig) -> Scenario:
    if cfg.kind == "paper":
        if cfg.arrival_rate <= 0:
            raise ScenarioError("scenario.arrival_rate = 0: the paper scenario would have no traffic")
        net = paper.paper_network(cfg.arm_length, cfg.speed_limit)
        begin = max(cfg.begin, 0.0)
        end = cfg.end if cfg.end >= 0 else begin + cfg.episode_seconds
        return Scenario(net_file=net, tls_ids=[paper.TLS_ID], generated=cfg, begin=begin, end=end)
    window: tuple[float | None, float | None] = (None, None)
    additional: list[Path] = []
    if cfg.sumocfg:
        net, routes, window, additional = _read_sumocfg(Path(cfg.sumocfg))
    else:
        net = _existing(Path(cfg.net_file), "network (scenario.net_file)")
        routes = [_existing(Path(p.strip()), "route file (scenario.route_file)")
                  for p in cfg.route_file.split(",") if p.strip()]
    begin = cfg.begin if cfg.begin >= 0 else (window[0] if window[0] is not None else 0.0)
    end = cfg.end if cfg.end >= 0 else (window[1] if window[1] is not None else begin + cfg.episode_seconds)
    if end <= begin:
        raise ScenarioError(f"the episode window [{begin:g}, {end:g}) s is empty (scenario.begin/end, or the "
                            f"sumocfg's <time>)")
    net_root = _parse(net)
    edges, tls_ids = _read_network(net, net_root)
    tls = _pick_signals(net, tls_ids, cfg.tls_ids, cfg.tls_id)
    roots = [_check_routes(r, edges) for r in routes]
    _check_departures(routes, roots, begin, end, cfg.sumocfg or cfg.route_file)
    extra_roots = [_parse(a) for a in additional]  # vehicle types may live there
    routes = _check_routability(net, net_root, routes, roots, cfg.skip_unroutable, extra_roots)
    extra = ["--additional-files", ",".join(map(str, additional))] if additional else []
    return Scenario(net_file=net, tls_ids=tls, route_files=routes, begin=begin, end=end, extra_args=extra)


def _existing(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ScenarioError(f"{what} not found: {path}")
    return path.resolve()


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ScenarioError(f"{path} is not well-formed XML: {e}") from None


# what dist_tlc takes from a .sumocfg; it sets the simulation options itself (step length 1 s, its
# teleport time, seed, outputs), so any other option there is not used, and a warning says which
_SUMOCFG_USED = {"net-file", "route-files", "additional-files", "begin", "end"}


def _read_sumocfg(path: Path) -> tuple[Path, list[Path], tuple[float | None, float | None], list[Path]]:
    """(network, route files, (begin, end) of its <time> section where given, additional files)."""
    root = _parse(_existing(path, "SUMO config (scenario.sumocfg)"))
    base = path.resolve().parent

    def values(tag: str) -> list[str]:
        found = [el.get("value", "") for el in root.iter(tag)]
        return [v.strip() for s in found for v in s.split(",") if v.strip()]

    nets = values("net-file")
    if len(nets) != 1:
        raise ScenarioError(f"{path}: expected exactly one <net-file value=...>, found {len(nets)}")
    routes = values("route-files")
    if not routes:
        raise ScenarioError(f"{path}: no <route-files value=...>; the scenario needs traffic")
    net = _existing(base / nets[0], f"network named in {path}")

    def time_of(tag: str) -> float | None:
        found = values(tag)
        if not found:
            return None
        try:
            return float(found[0])
        except ValueError:
            raise ScenarioError(f"{path}: <{tag} value={found[0]!r}> is not a number of seconds") from None
    window = (time_of("begin"), time_of("end"))
    additional = [_existing(base / a, f"additional file named in {path}") for a in values("additional-files")]
    unused = sorted({el.tag for section in root for el in section} - _SUMOCFG_USED)
    if unused:
        LOG.warning("%s: dist_tlc uses its net, route and additional files and its <time> window, and sets the "
                    "other simulation options itself; not used: %s", path, ", ".join(unused))
    return net, [_existing(base / r, f"route file named in {path}") for r in routes], window, additional


def _read_network(net: Path, root: ET.Element) -> tuple[set[str], list[str]]:
    if root.tag != "net":
        raise ScenarioError(f"{net}: root element is <{root.tag}>, expected a SUMO network <net>")
    edges = {e.get("id", "") for e in root.iter("edge") if e.get("function") != "internal"}
    tls = sorted({t.get("id", "") for t in root.iter("tlLogic")})
    return edges, tls


def _pick_signals(net: Path, tls_ids: list[str], wanted_many: str, wanted_one: str) -> list[str]:
    """The signals to control: scenario.tls_ids ('all' or a list), else scenario.tls_id, else the only one."""
    if not tls_ids:
        raise ScenarioError(f"{net} has no traffic light (<tlLogic>); dist_tlc controls signalised junctions")
    if wanted_many and wanted_one:
        raise ScenarioError("set scenario.tls_ids or scenario.tls_id, not both")
    if wanted_many.strip() == "all":
        return list(tls_ids)
    wanted = [t.strip() for t in wanted_many.split(",") if t.strip()] or ([wanted_one] if wanted_one else [])
    if wanted:
        unknown = [t for t in wanted if t not in tls_ids]
        if unknown:
            key = "scenario.tls_ids" if wanted_many else "scenario.tls_id"
            raise ScenarioError(f"{net} has no traffic light {unknown[0]!r} ({key}); it has {tls_ids[:20]}"
                                f"{' ...' if len(tls_ids) > 20 else ''}")
        return sorted(set(wanted))
    if len(tls_ids) > 1:
        raise ScenarioError(f"{net} has {len(tls_ids)} traffic lights {tls_ids[:10]}; set scenario.tls_ids = \"all\" "
                            "to control every one, or list them (or scenario.tls_id for one)")
    return list(tls_ids)


_NOT_A_TIME = ("triggered", "containerTriggered", "now", "split", "begin")


def _check_departures(routes: list[Path], roots: list[ET.Element], begin: float, end: float, where: str) -> None:
    """An episode in which no vehicle can depart is an error, not a run of zeros. Vehicles and trips
    depart at `depart`; a flow spans [begin, end) (SUMO's defaults: 0 and 24 h)."""
    first, last, any_vehicle = float("inf"), float("-inf"), False
    for root in roots:
        for el in root:
            try:
                if el.tag in ("vehicle", "trip"):
                    raw = el.get("depart", "0")
                    if raw in _NOT_A_TIME:
                        return  # SUMO decides at run time
                    t0 = t1 = float(raw)
                elif el.tag == "flow":
                    t0, t1 = float(el.get("begin", "0")), float(el.get("end", "86400"))
                else:
                    continue
            except ValueError:
                return  # a time format we do not read (SUMO accepts h:m:s): SUMO decides
            any_vehicle = True
            if t1 >= begin and t0 < end:
                return
            first, last = min(first, t0), max(last, t1)
    span = f"departures span {first:g}-{last:g} s" if any_vehicle else "they define no vehicle, trip or flow"
    raise ScenarioError(f"no vehicle departs in the episode window [{begin:g}, {end:g}) s of {where} "
                        f"({', '.join(map(str, routes))}): {span}. Set scenario.begin / scenario.end (or the "
                        "sumocfg's <time><begin>/<end>) to a window with traffic")


def _check_routes(path: Path, edges: set[str]) -> ET.Element:
    root = _parse(path)
    used: list[str] = []
    for el in root.iter():
        if el.tag == "route" and el.get("edges"):
            used += el.get("edges", "").split()
        if el.tag in ("trip", "flow", "vehicle"):
            used += [el.get(k) for k in ("from", "to") if el.get(k)]
            used += (el.get("via") or "").split()
    unknown = sorted({e for e in used if e not in edges})
    if unknown:
        raise ScenarioError(f"{path} uses edges that the network does not have: {unknown[:5]}"
                            f"{' ...' if len(unknown) > 5 else ''} (is it the route file of another network?)")
    return root


# ------------------------------------------------------------------ routability of the demand
# SUMO routes a <trip> (and a <flow from= to=>) when the vehicle is inserted and stops with "has no
# valid route" when no path exists for the vehicle's class; an explicit <route edges=...> fails the
# same way when two consecutive edges are not connected. The check below decides this from the
# network's <connection>s and lane permissions, the way SUMO's router does (a class may use an edge
# when one of its lanes allows it, and a connection when its lanes allow it), on the XML already
# parsed: no sumolib net object, and reachability costs one strongly-connected-components pass per
# vehicle class plus a small search per distinct departure edge.
_DEFAULT_VCLASS = {"DEFAULT_VEHTYPE": "passenger", "DEFAULT_BIKETYPE": "bicycle", "DEFAULT_PEDTYPE": "pedestrian",
                   "DEFAULT_TAXITYPE": "taxi", "DEFAULT_RAILTYPE": "rail", "DEFAULT_CONTAINERTYPE": "ignoring"}
_VEHICLES = ("trip", "flow", "vehicle")
_SHOWN = 5  # unroutable definitions named in the error


def _permissions(el: ET.Element) -> tuple[bool, frozenset[str]]:
    """(is_allow_list, classes) from a lane's allow / disallow attributes."""
    if el.get("allow") is not None:
        return True, frozenset(el.get("allow", "").split())
    return False, frozenset((el.get("disallow") or "").split())


def _allows(perm: tuple[bool, frozenset[str]], vclass: str) -> bool:
    is_allow, classes = perm
    if is_allow:
        return "all" in classes or vclass in classes
    return "all" not in classes and vclass not in classes


class _RoadGraph:
    """Which edges a vehicle class may use and reach, from a parsed .net.xml."""

    def __init__(self, root: ET.Element):
        self.lane_perm: dict[str, tuple[bool, frozenset[str]]] = {}
        self.lanes: dict[str, list[str]] = {}  # normal edge -> its lane ids
        for edge in root.iter("edge"):
            normal = edge.get("function", "normal") == "normal"
            eid = edge.get("id", "")
            for lane in edge.iter("lane"):
                lid = lane.get("id", "")
                self.lane_perm[lid] = _permissions(lane)
                if normal:
                    self.lanes.setdefault(eid, []).append(lid)
        self.conns: dict[str, list[tuple[str, str, str, str]]] = {}  # from edge -> (to edge, from lane, to lane, via)
        for c in root.iter("connection"):
            f, t = c.get("from", ""), c.get("to", "")
            if f in self.lanes and t in self.lanes:
                self.conns.setdefault(f, []).append(
                    (t, f"{f}_{c.get('fromLane')}", f"{t}_{c.get('toLane')}", c.get("via") or ""))
        self._succ: dict[str, dict[str, set[str]]] = {}
        self._scc: dict[str, tuple[dict[str, int], list[set[int]]]] = {}
        self._reach: dict[tuple[str, int], set[int]] = {}

    def _lane_ok(self, lane: str, vclass: str) -> bool:
        perm = self.lane_perm.get(lane)
        return perm is None or _allows(perm, vclass)

    def usable(self, edge: str, vclass: str) -> bool:
        return any(self._lane_ok(l, vclass) for l in self.lanes.get(edge, ()))

    def successors(self, vclass: str) -> dict[str, set[str]]:
        succ = self._succ.get(vclass)
        if succ is None:
            succ = {e: set() for e in self.lanes if self.usable(e, vclass)}
            for f, conns in self.conns.items():
                if f not in succ:
                    continue
                for t, fl, tl, via in conns:
                    if t in succ and self._lane_ok(fl, vclass) and self._lane_ok(tl, vclass) \
                            and (not via or self._lane_ok(via, vclass)):
                        succ[f].add(t)
            self._succ[vclass] = succ
        return succ

    def _components(self, vclass: str) -> tuple[dict[str, int], list[set[int]]]:
        """Strongly connected components (iterative Tarjan) and the condensed graph's edges."""
        got = self._scc.get(vclass)
        if got is not None:
            return got
        succ = self.successors(vclass)
        index: dict[str, int] = {}
        low: dict[str, int] = {}
        comp: dict[str, int] = {}
        stack: list[str] = []
        on_stack: set[str] = set()
        counter = 0
        n_comp = 0
        for root in succ:
            if root in index:
                continue
            work = [(root, iter(succ[root]))]
            index[root] = low[root] = counter
            counter += 1
            stack.append(root)
            on_stack.add(root)
            while work:
                node, it = work[-1]
                for nxt in it:
                    if nxt not in index:
                        index[nxt] = low[nxt] = counter
                        counter += 1
                        stack.append(nxt)
                        on_stack.add(nxt)
                        work.append((nxt, iter(succ[nxt])))
                        break
                    if nxt in on_stack:
                        low[node] = min(low[node], index[nxt])
                else:
                    work.pop()
                    if work:
                        parent = work[-1][0]
                        low[parent] = min(low[parent], low[node])
                    if low[node] == index[node]:
                        while True:
                            member = stack.pop()
                            on_stack.discard(member)
                            comp[member] = n_comp
                            if member == node:
                                break
                        n_comp += 1
        dag: list[set[int]] = [set() for _ in range(n_comp)]
        for f, ts in succ.items():
            for t in ts:
                if comp[f] != comp[t]:
                    dag[comp[f]].add(comp[t])
        self._scc[vclass] = (comp, dag)
        return comp, dag

    def reaches(self, vclass: str, src: str, dst: str) -> bool:
        succ = self.successors(vclass)  # its keys: the edges the class may use
        if src not in succ or dst not in succ:
            return False
        if src == dst:
            return True
        comp, dag = self._components(vclass)
        key = (vclass, comp[src])
        seen = self._reach.get(key)
        if seen is None:  # every component reachable from src's, searched once per departure component
            seen = {comp[src]}
            todo = [comp[src]]
            while todo:
                for nxt in dag[todo.pop()]:
                    if nxt not in seen:
                        seen.add(nxt)
                        todo.append(nxt)
            self._reach[key] = seen
        return comp[dst] in seen

    def connected(self, vclass: str, edges: list[str]) -> bool:
        """An explicit route: every edge usable by the class and each one leading to the next."""
        succ = self.successors(vclass)
        return all(e in succ for e in edges) and all(b in succ[a] for a, b in zip(edges, edges[1:]))


def _vehicle_classes(roots: list[ET.Element]) -> dict[str, list[str]]:
    """type id -> the vehicle classes a vehicle of that type may get (several for a vTypeDistribution)."""
    classes = {k: [v] for k, v in _DEFAULT_VCLASS.items()}
    for root in roots:
        for vt in root.iter("vType"):
            classes[vt.get("id", "")] = [vt.get("vClass") or "passenger"]
    for root in roots:
        for dist in root.iter("vTypeDistribution"):
            members = [vt.get("id", "") for vt in dist.iter("vType")] + (dist.get("vTypes") or "").split()
            classes[dist.get("id", "")] = sorted({c for m in members for c in classes.get(m, ["passenger"])})
    return classes


def _unroutable(root: ET.Element, graph: _RoadGraph, classes: dict[str, list[str]]) -> tuple[list[tuple[ET.Element, str]], int]:
    """(unroutable vehicle definitions with why, number of definitions checked) of one route file."""
    routes = {r.get("id", ""): [r] for r in root.findall("route") if r.get("id")}
    for dist in root.findall("routeDistribution"):
        routes[dist.get("id", "")] = [r for r in dist.iter("route")]
    bad: list[tuple[ET.Element, str]] = []
    checked = 0
    for el in root:
        if el.tag not in _VEHICLES:
            continue
        vclasses = classes.get(el.get("type") or "DEFAULT_VEHTYPE", ["passenger"])
        if el.get("from") and el.get("to"):
            stops = [el.get("from", ""), *(el.get("via") or "").split(), el.get("to", "")]
            checked += 1
            for vc in vclasses:
                if not all(graph.reaches(vc, a, b) for a, b in zip(stops, stops[1:])):
                    via = f" via {' '.join(stops[1:-1])!r}" if len(stops) > 2 else ""
                    bad.append((el, f"from {stops[0]!r} to {stops[-1]!r}{via}, {vc}"))
                    break
            continue
        nested = [r for r in el.iter("route") if r.get("edges")] or \
                 [r for d in el.iter("routeDistribution") for r in d.iter("route")]
        candidates = nested or routes.get(el.get("route") or "", [])
        candidates = [r for r in candidates if r.get("edges")]
        if not candidates:  # fromJunction / fromTaz / fromXY, or a route defined elsewhere: SUMO's to judge
            continue
        checked += 1
        for vc in vclasses:
            broken = next((r for r in candidates if not graph.connected(vc, r.get("edges", "").split())), None)
            if broken is not None:
                edges = broken.get("edges", "").split()
                bad.append((el, f"route {' '.join(edges[:4])}{' ...' if len(edges) > 4 else ''} is not connected, {vc}"))
                break
    return bad, checked


def _check_routability(net: Path, net_root: ET.Element, routes: list[Path], roots: list[ET.Element], skip: bool,
                       extra_roots: list[ET.Element] = ()) -> list[Path]:
    """Refuse route files with vehicles that cannot be routed, or (skip) point at filtered copies.
    extra_roots: other parsed files (additional files) whose vehicle types the routes may use."""
    if not any(el.tag in _VEHICLES for root in roots for el in root):
        return routes
    graph = _RoadGraph(net_root)
    classes = _vehicle_classes([*roots, *extra_roots])
    out = []
    for path, root in zip(routes, roots):
        bad, checked = _unroutable(root, graph, classes)
        if not bad:
            out.append(path)
            continue
        shown = ", ".join(f"{el.get('id')!r} ({why})" for el, why in bad[:_SHOWN])
        more = f" and {len(bad) - _SHOWN} more" if len(bad) > _SHOWN else ""
        if not skip:
            raise ScenarioError(
                f"{path}: {len(bad)} of {checked} trips/flows/vehicles cannot be routed on {net.name} for their "
                f"vehicle class: {shown}{more}. No road leads from the departure to the arrival edge (a network "
                "in parts that no road joins, or a lane that forbids the class); fix the demand, or set "
                "scenario.skip_unroutable = true to drop them")
        filtered = _filtered_copy(path, root, [el for el, _ in bad])
        LOG.warning("%s: dropped %d of %d trips/flows/vehicles that cannot be routed on %s (%s%s); "
                    "the scenario uses %s", path, len(bad), checked, net.name, shown, more, filtered)
        out.append(filtered)
    return out


def _filtered_copy(path: Path, root: ET.Element, drop: list[ET.Element]) -> Path:
    """The route file without `drop`, written once under the temp folder, named by its content, so that
    every actor process of a run loads the same file and a reload reuses it."""
    for el in drop:
        root.remove(el)
    text = ET.tostring(root, encoding="unicode")
    digest = hashlib.sha256(f"{path}\n{text}".encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "dist_tlc_routes"
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{path.name.split('.')[0]}.{digest}.routable.rou.xml"
    if not out.is_file():
        tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
        tmp.write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n")
        os.replace(tmp, out)  # atomic: actors loading at once never see half a file
    return out


def network_layout(scenario: Scenario) -> dict[str, tuple[list[str], list[str]]]:
    """tls id -> (green phase states, incoming lanes) of every controlled signal, from the network file.

    The learner builds its model from this without starting a simulation; the env reads the same
    from libsumo, and a test checks that both agree.
    """
    root = _parse(scenario.net_file)
    logics: dict[str, ET.Element] = {}
    for t in root.iter("tlLogic"):
        logics.setdefault(t.get("id", ""), t)  # the first program of a signal, as libsumo lists it
    incoming: dict[str, set[str]] = {tls: set() for tls in scenario.tls_ids}
    for c in root.iter("connection"):
        tl = c.get("tl")
        if tl in incoming:
            incoming[tl].add(f"{c.get('from')}_{c.get('fromLane')}")
    out = {}
    for tls in scenario.tls_ids:
        if tls not in logics:
            raise ScenarioError(f"{scenario.net_file} has no traffic light {tls!r}")
        out[tls] = (green_phases([p.get("state", "") for p in logics[tls].iter("phase")]), sorted(incoming[tls]))
    return out


def signal_layout(scenario: Scenario) -> tuple[list[str], list[str]]:
    """(green phase states, incoming lanes) of the first controlled signal (the only one of a
    single-signal scenario)."""
    return network_layout(scenario)[scenario.tls_id]
