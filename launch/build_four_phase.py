#!/usr/bin/env python
"""Build the shipped four-phase junction: a user-style SUMO network with protected left turns.

    python launch/build_four_phase.py --out configs/nets/four_phase

The paper's intersection has one lane per arm and two green phases. Real junctions have more:
this one has two lanes on every approach (the right lane for through and right-turning traffic,
the left lane for left turns only), so netconvert gives its signal program four green phases
(north-south through, north-south protected left, east-west through, east-west protected left).
Demand is asymmetric, like a main road crossing a side road: east-west carries 1.7 times the
north-south traffic. It is written as SUMO `<flow probability=...>` elements, so every
`--seed` SUMO is started with (every episode seed here) draws different arrivals from the same
rates. Nothing in the trainer knows about this network: it is loaded through
`[scenario] kind = "files"`, exactly like a network a user brings (configs/a3c_four_phase.toml).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.scenario.netconvert import run_netconvert

ARM_M = 200.0
SPEED = 13.89
ARMS = {"N": (0.0, ARM_M), "S": (0.0, -ARM_M), "E": (ARM_M, 0.0), "W": (-ARM_M, 0.0)}
# arm -> (through, right, left) exit arm, for traffic driving on the right
TURNS = {"N": ("S", "W", "E"), "S": ("N", "E", "W"), "E": ("W", "N", "S"), "W": ("E", "S", "N")}
# vehicles per second entering from each arm, per movement (through, right, left): main road E-W
DEMANDS = {
    # the shipped junction: left turns find gaps in the oncoming traffic
    "main-side": {"E": (0.07, 0.02, 0.03), "W": (0.07, 0.02, 0.03), "N": (0.035, 0.015, 0.02),
                  "S": (0.035, 0.015, 0.02)},
    # twice the main road's left turns against 1.25x its oncoming through traffic: protected lefts matter
    "heavy-left": {"E": (0.0875, 0.02, 0.06), "W": (0.0875, 0.02, 0.06), "N": (0.035, 0.015, 0.02),
                   "S": (0.035, 0.015, 0.02)},
}
HORIZON_S = 100000  # flows run longer than any episode; the episode length cuts them


def build(out: Path, demand: str = "main-side") -> Path:
    rates = DEMANDS[demand]
    out.mkdir(parents=True, exist_ok=True)
    nodes = ['<node id="C" x="0" y="0" type="traffic_light"/>']
    nodes += [f'<node id="{a}" x="{x}" y="{y}" type="priority"/>' for a, (x, y) in ARMS.items()]
    edges = [f'<edge id="{a}2{b}" from="{a}" to="{b}" numLanes="2" speed="{SPEED}"/>'
             for arm in ARMS for a, b in ((arm, "C"), ("C", arm))]
    conns = []
    for arm, (through, right, left) in TURNS.items():
        conns += [f'<connection from="{arm}2C" to="C2{right}" fromLane="0" toLane="0"/>',
                  f'<connection from="{arm}2C" to="C2{through}" fromLane="0" toLane="0"/>',
                  f'<connection from="{arm}2C" to="C2{left}" fromLane="1" toLane="1"/>']
    (out / "four_phase.nod.xml").write_text("<nodes>\n  " + "\n  ".join(nodes) + "\n</nodes>\n")
    (out / "four_phase.edg.xml").write_text("<edges>\n  " + "\n  ".join(edges) + "\n</edges>\n")
    (out / "four_phase.con.xml").write_text("<connections>\n  " + "\n  ".join(conns) + "\n</connections>\n")
    net = out / "four_phase.net.xml"
    run_netconvert(["-n", str(out / "four_phase.nod.xml"), "-e", str(out / "four_phase.edg.xml"),
                    "-x", str(out / "four_phase.con.xml"), "-o", str(net), "--no-turnarounds", "true",
                    "--tls.default-type", "static", "--tls.left-green.time", "6", "--xml-validation", "never",
                    "--output.street-names", "false"])
    flows = []
    for arm, (through, right, left) in TURNS.items():
        for exit_arm, p in zip((through, right, left), rates[arm]):
            flows.append(f'<flow id="{arm}{exit_arm}" from="{arm}2C" to="C2{exit_arm}" begin="0" end="{HORIZON_S}" '
                         f'probability="{p}" departLane="best" departSpeed="max"/>')
    (out / "four_phase.rou.xml").write_text("<routes>\n  " + "\n  ".join(flows) + "\n</routes>\n")
    (out / "four_phase.sumocfg").write_text(
        '<configuration>\n  <input>\n    <net-file value="four_phase.net.xml"/>\n'
        '    <route-files value="four_phase.rou.xml"/>\n  </input>\n</configuration>\n')
    return out / "four_phase.sumocfg"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("configs/nets/four_phase"))
    ap.add_argument("--demand", choices=sorted(DEMANDS), default="main-side",
                    help="main-side: the shipped junction; heavy-left: configs/nets/four_phase_heavy_left")
    args = ap.parse_args()
    print(build(args.out, args.demand))


if __name__ == "__main__":
    main()
