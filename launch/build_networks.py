#!/usr/bin/env python
"""Build the shipped multi-signal scenarios with SUMO's own tools (docs/networks.md).

    python launch/build_networks.py                      # all of them, into configs/nets/<name>/
    python launch/build_networks.py --only grid2x2 --out /tmp/nets
    python launch/build_networks.py --pictures           # also docs/networks/<name>.png

Each scenario is a folder configs/nets/<name>/ holding <name>.net.xml, <name>.rou.xml and
<name>.sumocfg (paths relative to it), loaded like any user's files (`[scenario] kind = "files"`,
tls_ids = "all"; configs/<name>_baselines.toml):

- grid4x4: netgenerate's 4x4 grid, 200 m blocks, a 200 m fringe road on every side of every edge
  junction (16 signals, 4 approaches each), 2 lanes per approach: the right lane through + right,
  the left lane through + left. netconvert's static program: two 42 s greens (north-south,
  east-west) with 3 s yellows, left turns on a permissive green (they yield to oncoming traffic).
  5,400 veh/h over 160 origin-destination pairs, 0-3600 s.
- arterial5: a 1,600 m main road (east-west, 2 lanes each way) with 5 signalised side-street
  crossings 275 m apart (1 lane each way, 200 m to the fringe); plain XML through netconvert, the
  same kind of static program. 792 veh/h into each end of the main road, 108 veh/h into each of
  the 10 side-street entries (2,664 veh/h in all), 0-3600 s.
- grid4x4_peak: the grid4x4 network and pairs with a morning peak: 07:00-08:00 (the sumocfg's
  <time> window [25200, 28800)), 5 intervals of 12 minutes at 3,600 / 5,400 / 7,200 / 5,400 /
  3,600 veh/h.
- grid2x2: a tiny 2x2 grid (4 signals, 150 m blocks, 1 lane per approach), 600 veh/h over 24
  pairs, 0-300 s, for tests.

Demand is SUMO Poisson flows, `<flow period="exp(RATE)">` (RATE vehicles per second) between
fringe edges; SUMO draws the arrivals from its --seed, so every episode seed gives other
arrivals. On the grids randomTrips.py (fixed --seed) picks the origin-destination pairs among the
fringe edges and writes the flows (the total insertion rate split evenly over them); on the
arterial the flows are written here (main-road through traffic, turns to and from the side
streets, side-street crossings). SUMO routes each `<flow from= to=>` when a vehicle is inserted.
Everything is deterministic: the same SUMO version writes the same files (the test compares the
committed files with a fresh build, tests/test_networks.py).
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Callable, NamedTuple

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.scenario.netconvert import netconvert_binary, sumo_binary, sumo_tool

ROOT = Path(__file__).resolve().parent.parent
SPEED = 13.89  # m/s, 50 km/h on every road
TRIPS_SEED = 42  # randomTrips.py --seed: the origin-destination pairs of the grids
DEPART = {"departLane": "best", "departSpeed": "max"}


# ------------------------------------------------------------------------------ SUMO's tools
def _run(cmd: list[str], cwd: Path) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        raise RuntimeError(f"{Path(cmd[0]).name} failed ({' '.join(cmd)}):\n{proc.stderr}{proc.stdout}")


# ------------------------------------------------------------------------------ scenarios
class Grid(NamedTuple):
    """A netgenerate grid and randomTrips.py flows over it. (A NamedTuple, not a dataclass: the
    tests import this script by path, outside sys.modules, where dataclasses cannot resolve it.)"""

    number: int  # junctions per side
    lanes: int  # lanes per direction of every road
    rate_per_hour: tuple[float, ...]  # total insertion rate; several values: equal intervals of [begin, end)
    flows: int  # origin-destination pairs randomTrips.py draws
    begin: int = 0
    end: int = 3600
    time_window: bool = False  # write the [begin, end) window into the sumocfg's <time>
    block_m: float = 200.0
    fringe_m: float = 200.0


GRID4X4 = Grid(number=4, lanes=2, rate_per_hour=(5400.0,), flows=160)
# the same network and origin-destination pairs; a peak from 2/3 to 4/3 of grid4x4's rate and back
PEAK_FACTORS = (1.0, 1.5, 2.0, 1.5, 1.0)
PEAK_BASE_PER_HOUR = 3600.0
GRID4X4_PEAK = Grid(number=4, lanes=2, rate_per_hour=tuple(PEAK_BASE_PER_HOUR * f for f in PEAK_FACTORS),
                    flows=160, begin=25200, end=28800, time_window=True)
GRID2X2 = Grid(number=2, lanes=1, rate_per_hour=(600.0,), flows=24, end=300, block_m=150.0, fringe_m=150.0)


def grid_tls_ids(number: int) -> list[str]:
    """netgenerate's grid junction ids: a column letter and a row number (A0 .. D3)."""
    return [f"{chr(ord('A') + i)}{j}" for i in range(number) for j in range(number)]


def build_grid(name: str, grid: Grid, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    net = f"{name}.net.xml"
    _run([sumo_binary("netgenerate"), "--grid", "--grid.number", str(grid.number),
          "--grid.length", f"{grid.block_m:g}", "--grid.attach-length", f"{grid.fringe_m:g}",
          "--default.lanenumber", str(grid.lanes), "--default.speed", f"{SPEED:g}",
          "--tls.set", ",".join(grid_tls_ids(grid.number)), "--tls.default-type", "static",
          "--no-turnarounds", "true", "--output-file", net], cwd=out)
    with tempfile.TemporaryDirectory(prefix="build_networks_") as tmp:
        trips = Path(tmp) / "flows.xml"
        _run([sys.executable, str(sumo_tool("randomTrips.py")), "--net-file", str(out / net),
              "--output-trip-file", str(trips), "--seed", str(TRIPS_SEED), "--fringe-factor", "max",
              "--min-distance.fringe", f"{grid.block_m * 1.5:g}",  # no trips back out where they came in
              "--flows", str(grid.flows), "--poisson", "--begin", str(grid.begin), "--end", str(grid.end),
              "--insertion-rate", *[f"{r:g}" for r in grid.rate_per_hour], "--prefix", "f"], cwd=Path(tmp))
        flows = [dict(el.attrib) for el in ET.parse(trips).getroot().iter("flow")]
    _write_routes(out / f"{name}.rou.xml", flows,
                  f"{grid.flows} origin-destination pairs drawn by randomTrips.py (seed {TRIPS_SEED}), "
                  f"{' / '.join(f'{r:g}' for r in grid.rate_per_hour)} veh/h in all")
    return _write_sumocfg(out, name, (grid.begin, grid.end) if grid.time_window else None)


# the arterial: a main road west-east, 2 lanes each way, crossed by 1-lane side streets
ART_N = 5
ART_SPACING_M = 275.0
ART_END_M = 250.0  # main road beyond the first and last crossing
ART_SIDE_M = 200.0
# vehicles per second, as Poisson flows
ART_MAIN_THROUGH = 0.16  # from each end of the main road to the other
ART_MAIN_TURN = 0.006  # from each end of the main road to each side-street exit (10 of them)
ART_SIDE_ACROSS = 0.014  # from each side-street entry straight across the main road
ART_SIDE_TO_MAIN = 0.008  # from each side-street entry to each end of the main road


def arterial_tls_ids() -> list[str]:
    return [f"J{i}" for i in range(ART_N)]


def build_arterial(name: str, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    xs = [i * ART_SPACING_M for i in range(ART_N)]
    nodes = [f'<node id="W" x="{-ART_END_M:g}" y="0" type="priority"/>',
             f'<node id="E" x="{xs[-1] + ART_END_M:g}" y="0" type="priority"/>']
    for i, x in enumerate(xs):
        nodes += [f'<node id="J{i}" x="{x:g}" y="0" type="traffic_light"/>',
                  f'<node id="N{i}" x="{x:g}" y="{ART_SIDE_M:g}" type="priority"/>',
                  f'<node id="S{i}" x="{x:g}" y="{-ART_SIDE_M:g}" type="priority"/>']
    main = ["W", *arterial_tls_ids(), "E"]
    edges = []
    for a, b in zip(main, main[1:]):
        edges += [f'<edge id="{a}{b}" from="{a}" to="{b}" numLanes="2" speed="{SPEED:g}" priority="3"/>',
                  f'<edge id="{b}{a}" from="{b}" to="{a}" numLanes="2" speed="{SPEED:g}" priority="3"/>']
    for i in range(ART_N):
        for side in ("N", "S"):
            edges += [f'<edge id="{side}{i}J{i}" from="{side}{i}" to="J{i}" numLanes="1" speed="{SPEED:g}" priority="1"/>',
                      f'<edge id="J{i}{side}{i}" from="J{i}" to="{side}{i}" numLanes="1" speed="{SPEED:g}" priority="1"/>']
    # plain XML in the scenario's folder, converted there with relative names (the net's header
    # comment then names no temporary or absolute path), then removed: the folder keeps three files
    nod, edg = out / f"{name}.nod.xml", out / f"{name}.edg.xml"
    nod.write_text("<nodes>\n  " + "\n  ".join(nodes) + "\n</nodes>\n")
    edg.write_text("<edges>\n  " + "\n  ".join(edges) + "\n</edges>\n")
    try:
        _run([netconvert_binary(), "--node-files", nod.name, "--edge-files", edg.name, "--output-file", f"{name}.net.xml",
              "--no-turnarounds", "true", "--tls.default-type", "static", "--xml-validation", "never",
              "--output.street-names", "false"], cwd=out)
    finally:
        nod.unlink()
        edg.unlink()
    last = ART_N - 1
    flows = []

    def flow(fid: str, src: str, dst: str, rate: float) -> None:
        flows.append({"id": fid, "begin": "0", "end": "3600", "period": f"exp({rate:g})", "from": src, "to": dst})
    flow("WE", "WJ0", f"J{last}E", ART_MAIN_THROUGH)
    flow("EW", "EJ" + str(last), "J0W", ART_MAIN_THROUGH)
    for i in range(ART_N):
        for side, other in (("N", "S"), ("S", "N")):
            flow(f"W{side}{i}", "WJ0", f"J{i}{side}{i}", ART_MAIN_TURN)
            flow(f"E{side}{i}", f"EJ{last}", f"J{i}{side}{i}", ART_MAIN_TURN)
            flow(f"{side}{i}{other}", f"{side}{i}J{i}", f"J{i}{other}{i}", ART_SIDE_ACROSS)
            flow(f"{side}{i}W", f"{side}{i}J{i}", "J0W", ART_SIDE_TO_MAIN)
            flow(f"{side}{i}E", f"{side}{i}J{i}", f"J{last}E", ART_SIDE_TO_MAIN)
    _write_routes(out / f"{name}.rou.xml", flows, "Poisson flows, main-road through traffic, turns and side-street crossings")
    return _write_sumocfg(out, name, None)


def _write_routes(path: Path, flows: list[dict[str, str]], how: str) -> None:
    """The flows as SUMO <flow>s, one a line, vehicles inserted on the best lane at full speed."""
    note = f"{path.name}: built by launch/build_networks.py; {how}".replace("--", "-")  # not allowed in a comment
    lines = [f"<!-- {note} -->"]
    for f in flows:
        attrs = {k: f[k] for k in ("id", "begin", "end") if k in f}
        attrs.update({k: v for k, v in f.items() if k not in attrs and k not in DEPART})
        attrs["period"] = f"exp({flow_rate(f):.6g})"  # randomTrips.py writes 0.004687500000000001
        attrs.update(DEPART)
        lines.append("<flow " + " ".join(f'{k}="{v}"' for k, v in attrs.items()) + "/>")
    path.write_text("<routes>\n  " + "\n  ".join(lines) + "\n</routes>\n")


def _write_sumocfg(out: Path, name: str, window: tuple[int, int] | None) -> Path:
    time = (f"  <time>\n    <begin value=\"{window[0]}\"/>\n    <end value=\"{window[1]}\"/>\n  </time>\n"
            if window else "")
    path = out / f"{name}.sumocfg"
    path.write_text(f'<configuration>\n  <input>\n    <net-file value="{name}.net.xml"/>\n'
                    f'    <route-files value="{name}.rou.xml"/>\n  </input>\n{time}</configuration>\n')
    return path


SCENARIOS: dict[str, Callable[[Path], Path]] = {
    "grid4x4": lambda out: build_grid("grid4x4", GRID4X4, out),
    "arterial5": lambda out: build_arterial("arterial5", out),
    "grid4x4_peak": lambda out: build_grid("grid4x4_peak", GRID4X4_PEAK, out),
    "grid2x2": lambda out: build_grid("grid2x2", GRID2X2, out),
}
TITLES = {
    "grid4x4": "grid4x4: 4x4 grid, 200 m blocks, 2 lanes per approach",
    "arterial5": "arterial5: 5 crossings of a 2+2-lane main road",
    "grid4x4_peak": "grid4x4_peak: the 4x4 grid, 07:00-08:00 peak",
    "grid2x2": "grid2x2: 2x2 grid, 1 lane per approach",
}


def build(name: str, out_root: Path) -> Path:
    """Write configs/nets-style folder out_root/<name>/ and return its .sumocfg."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)}")
    return SCENARIOS[name](out_root / name)


def flow_rate(flow: ET.Element | dict) -> float:
    """Vehicles per second of one <flow>: period="exp(R)" is R, probability=P is P, period=T is 1/T,
    vehsPerHour=V is V/3600."""
    get = flow.get
    period = get("period")
    if period:
        m = re.fullmatch(r"exp\((.*)\)", period)
        return float(m.group(1)) if m else 1.0 / float(period)
    if get("probability"):
        return float(get("probability"))
    if get("vehsPerHour"):
        return float(get("vehsPerHour")) / 3600.0
    raise ValueError(f"flow {get('id')!r} has no rate (period, probability, vehsPerHour)")


def draw(name: str, out_root: Path, pictures: Path) -> Path:
    from dist_tlc.tools.netmap import draw_network
    net = out_root / name / f"{name}.net.xml"
    tls = sorted({t.get("id", "") for t in ET.parse(net).getroot().iter("tlLogic")})
    return draw_network(net, pictures / f"{name}.png", title=TITLES[name], controlled=tls)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help=f"comma-separated scenario names (default: all of {','.join(SCENARIOS)})")
    ap.add_argument("--out", type=Path, default=ROOT / "configs" / "nets", help="parent folder (default configs/nets)")
    ap.add_argument("--pictures", nargs="?", type=Path, const=ROOT / "docs" / "networks", default=None, metavar="DIR",
                    help="also draw each network to DIR/<name>.png (default DIR: docs/networks)")
    args = ap.parse_args()
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(SCENARIOS)
    unknown = [n for n in names if n not in SCENARIOS]
    if unknown:
        ap.error(f"unknown scenario(s) {', '.join(unknown)}; expected {', '.join(SCENARIOS)}")
    for name in names:
        print(build(name, args.out))
        if args.pictures is not None:
            print(draw(name, args.out, args.pictures))


if __name__ == "__main__":
    main()
