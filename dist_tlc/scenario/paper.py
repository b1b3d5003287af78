"""The paper's intersection: one signalised 4-arm junction, one lane in and one lane out per arm.

The network is plain SUMO XML shipped in `data/paper.net.xml`; `build_paper_network` regenerates
it with SUMO's `netconvert` (what the shipped file was made with). The demand is drawn from a
seed: each second, each of the four through directions (N->S, S->N, E->W, W->E) inserts a vehicle
with probability `arrival_rate` (paper: "a uniform probability distribution with the probability
0.1"). Drawing it in Python, not with SUMO's <flow probability>, makes the demand of a seed
inspectable and identical across SUMO versions.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .netconvert import run_netconvert

DATA_DIR = Path(__file__).parent / "data"
PAPER_NET = DATA_DIR / "paper.net.xml"
TLS_ID = "C"
# route id -> edges; the four through movements of the paper
ROUTES = {"NS": "N2C C2S", "SN": "S2C C2N", "EW": "E2C C2W", "WE": "W2C C2E"}
DEMANDS = {"symmetric": ("NS", "SN", "EW", "WE"), "ns_only": ("NS", "SN"), "ew_only": ("EW", "WE")}
# SUMO's default passenger car, written out so the camera and the docs agree on its size
VTYPE = ('<vType id="car" vClass="passenger" length="5.0" width="1.8" minGap="2.5" accel="2.6" '
         'decel="4.5" sigma="0.5" maxSpeed="13.89"/>')


def _nodes_xml(arm: float) -> str:
    return f"""<nodes>
  <node id="C" x="0" y="0" type="traffic_light"/>
  <node id="N" x="0" y="{arm}" type="priority"/>
  <node id="S" x="0" y="-{arm}" type="priority"/>
  <node id="E" x="{arm}" y="0" type="priority"/>
  <node id="W" x="-{arm}" y="0" type="priority"/>
</nodes>
"""


def _edges_xml(speed: float) -> str:
    pairs = [("N", "C"), ("C", "S"), ("S", "C"), ("C", "N"), ("E", "C"), ("C", "W"), ("W", "C"), ("C", "E")]
    rows = "\n".join(f'  <edge id="{a}2{b}" from="{a}" to="{b}" numLanes="1" speed="{speed}"/>' for a, b in pairs)
    return f"<edges>\n{rows}\n</edges>\n"


def build_paper_network(out: Path, arm_length: float = 200.0, speed_limit: float = 13.89) -> Path:
    """Run netconvert to write the paper network to `out` (needs the eclipse-sumo package)."""
    with tempfile.TemporaryDirectory() as tmp:
        nod, edg = Path(tmp) / "p.nod.xml", Path(tmp) / "p.edg.xml"
        nod.write_text(_nodes_xml(arm_length))
        edg.write_text(_edges_xml(speed_limit))
        run_netconvert(["-n", str(nod), "-e", str(edg), "-o", str(out), "--no-turnarounds", "true",
                        "--tls.default-type", "static", "--no-internal-links", "false",
                        "--output.street-names", "false", "--xml-validation", "never"])
    return out


def paper_network(arm_length: float = 200.0, speed_limit: float = 13.89, cache_dir: Path | None = None) -> Path:
    """The shipped network for the default geometry; other geometries are built once and cached."""
    if arm_length == 200.0 and abs(speed_limit - 13.89) < 1e-9:
        return PAPER_NET
    cache = cache_dir or Path(tempfile.gettempdir()) / "dist_tlc_nets"
    cache.mkdir(parents=True, exist_ok=True)
    out = cache / f"paper_arm{arm_length:g}_v{speed_limit:g}.net.xml"
    if not out.exists():
        tmp = out.with_suffix(f".{np.random.randint(1 << 30)}.tmp")
        build_paper_network(tmp, arm_length, speed_limit)
        tmp.replace(out)  # atomic, so parallel test workers never read half a file
    return out


def paper_arrivals(seed: int, episode_seconds: int, arrival_rate: float, demand: str = "symmetric") -> list[tuple[int, str]]:
    """(depart second, route id) of every vehicle of one episode, deterministic per seed."""
    routes = DEMANDS[demand]
    rng = np.random.default_rng(seed)
    draws = rng.random((episode_seconds, len(routes))) < arrival_rate
    return [(int(t), routes[j]) for t, j in zip(*np.nonzero(draws))]


def write_paper_routes(path: Path, seed: int, episode_seconds: int, arrival_rate: float,
                       demand: str = "symmetric") -> Path:
    """Write the .rou.xml of one episode's demand."""
    lines = ["<routes>", f"  {VTYPE}"]
    lines += [f'  <route id="{rid}" edges="{edges}"/>' for rid, edges in ROUTES.items()]
    for k, (t, rid) in enumerate(paper_arrivals(seed, episode_seconds, arrival_rate, demand)):
        lines.append(f'  <vehicle id="{rid}.{k}" type="car" route="{rid}" depart="{t}" '
                     f'departLane="best" departSpeed="max"/>')
    lines.append("</routes>\n")
    path.write_text("\n".join(lines))
    return path
