"""Resolve a scenario config into SUMO files, checking a user's network before SUMO sees it.

A user's files are parsed with the standard library so that a missing file, malformed XML, a
network without a traffic light, or routes over edges the network does not have is one
`ScenarioError` naming the file, not a SUMO traceback from inside a worker process.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from ..config import ScenarioConfig
from . import paper
from .signals import green_phases


class ScenarioError(ValueError):
    """A scenario file is missing, malformed, or does not fit the network."""


@dataclass
class Scenario:
    """The files of one scenario. For the paper scenario the routes are drawn per episode seed."""

    net_file: Path
    tls_id: str
    route_files: list[Path] = field(default_factory=list)  # fixed routes (user scenarios)
    generated: ScenarioConfig | None = None  # set for the paper scenario: routes come from a seed
    extra_args: list[str] = field(default_factory=list)

    def routes_for_seed(self, seed: int, workdir: Path) -> list[Path]:
        if self.generated is None:
            return list(self.route_files)
        g = self.generated
        out = workdir / f"paper_seed{seed}.rou.xml"
        return [paper.write_paper_routes(out, seed, g.episode_seconds, g.arrival_rate, g.demand)]


def load_scenario(cfg: ScenarioConfig) -> Scenario:
    if cfg.kind == "paper":
        net = paper.paper_network(cfg.arm_length, cfg.speed_limit)
        return Scenario(net_file=net, tls_id=paper.TLS_ID, generated=cfg)
    if cfg.sumocfg:
        net, routes = _read_sumocfg(Path(cfg.sumocfg))
    else:
        net = _existing(Path(cfg.net_file), "network (scenario.net_file)")
        routes = [_existing(Path(p.strip()), "route file (scenario.route_file)")
                  for p in cfg.route_file.split(",") if p.strip()]
    edges, tls_ids = _read_network(net)
    tls = _pick_tls(net, tls_ids, cfg.tls_id)
    for r in routes:
        _check_routes(r, edges)
    return Scenario(net_file=net, tls_id=tls, route_files=routes)


def _existing(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ScenarioError(f"{what} not found: {path}")
    return path.resolve()


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ScenarioError(f"{path} is not well-formed XML: {e}") from None


def _read_sumocfg(path: Path) -> tuple[Path, list[Path]]:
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
    return net, [_existing(base / r, f"route file named in {path}") for r in routes]


def _read_network(net: Path) -> tuple[set[str], list[str]]:
    root = _parse(net)
    if root.tag != "net":
        raise ScenarioError(f"{net}: root element is <{root.tag}>, expected a SUMO network <net>")
    edges = {e.get("id", "") for e in root.iter("edge") if e.get("function") != "internal"}
    tls = sorted({t.get("id", "") for t in root.iter("tlLogic")})
    return edges, tls


def _pick_tls(net: Path, tls_ids: list[str], wanted: str) -> str:
    if not tls_ids:
        raise ScenarioError(f"{net} has no traffic light (<tlLogic>); dist_tlc controls one signalised junction")
    if wanted:
        if wanted not in tls_ids:
            raise ScenarioError(f"{net} has no traffic light {wanted!r} (scenario.tls_id); it has {tls_ids}")
        return wanted
    if len(tls_ids) > 1:
        raise ScenarioError(f"{net} has {len(tls_ids)} traffic lights {tls_ids[:10]}; set scenario.tls_id to the one to control")
    return tls_ids[0]


def _check_routes(path: Path, edges: set[str]) -> None:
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


def signal_layout(scenario: Scenario) -> tuple[list[str], list[str]]:
    """(green phase states, incoming lanes) of the controlled signal, read from the network file.

    The learner builds its model from this without starting a simulation; the env reads the same
    from libsumo, and a test checks that both agree.
    """
    root = _parse(scenario.net_file)
    logic = next((t for t in root.iter("tlLogic") if t.get("id") == scenario.tls_id), None)
    if logic is None:
        raise ScenarioError(f"{scenario.net_file} has no traffic light {scenario.tls_id!r}")
    greens = green_phases([p.get("state", "") for p in logic.iter("phase")])
    incoming = sorted({f"{c.get('from')}_{c.get('fromLane')}" for c in root.iter("connection")
                       if c.get("tl") == scenario.tls_id})
    return greens, incoming
