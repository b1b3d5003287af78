"""A user's trip demand: an episode's result is a function of its scenario seed alone.

Reported on a city junction (real `<trip from= to=>` demand, loaded as scenario.kind = "files"):
max-pressure on a seed gave one mean time loss as the first episode of its env, and other values
when it ran after another seed in the same env, depending on PYTHONHASHSEED. Here a small grid
with alternative routes and trip demand heavy enough that every episode ends with vehicles still
in the network is evaluated the way the user did (launch/evaluate.py), seed B alone and seed B
after seed A, each in a fresh process under two hash seeds; every metric must be identical.
"""
from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from dist_tlc.scenario.netconvert import run_netconvert

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parent.parent
N = 3  # N x N signalised junctions, 150 m apart, an approach road in from every border side
SEED_A, SEED_B = 10, 11
EPISODE_SECONDS = 300


def grid_with_trips(tmp: Path) -> Path:
    """The network, an hour-style trip file (SUMO routes every trip at insertion) and a config."""
    nodes, edges = [], []
    for i in range(N):
        for j in range(N):
            nodes.append(f'<node id="J{i}{j}" x="{150 * i}" y="{150 * j}" type="traffic_light"/>')
    fringe_in, fringe_out = [], []
    for k in range(N):  # border nodes 100 m out, one per row/column end
        for name, (x, y), border in ((f"W{k}", (-100, 150 * k), f"J0{k}"), (f"E{k}", (150 * (N - 1) + 100, 150 * k), f"J{N - 1}{k}"),
                                     (f"S{k}", (150 * k, -100), f"J{k}0"), (f"N{k}", (150 * k, 150 * (N - 1) + 100), f"J{k}{N - 1}")):
            nodes.append(f'<node id="{name}" x="{x}" y="{y}" type="priority"/>')
            edges += [f'<edge id="{name}in" from="{name}" to="{border}" numLanes="1" speed="13.89"/>',
                      f'<edge id="{name}out" from="{border}" to="{name}" numLanes="1" speed="13.89"/>']
            fringe_in.append(f"{name}in")
            fringe_out.append(f"{name}out")
    for i in range(N):
        for j in range(N):
            for di, dj in ((1, 0), (0, 1)):
                if i + di < N and j + dj < N:
                    a, b = f"J{i}{j}", f"J{i + di}{j + dj}"
                    edges += [f'<edge id="{a}{b}" from="{a}" to="{b}" numLanes="1" speed="13.89"/>',
                              f'<edge id="{b}{a}" from="{b}" to="{a}" numLanes="1" speed="13.89"/>']
    (tmp / "grid.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    (tmp / "grid.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    run_netconvert(["-n", str(tmp / "grid.nod.xml"), "-e", str(tmp / "grid.edg.xml"), "-o", str(tmp / "grid.net.xml"),
                    "--no-turnarounds", "true", "--xml-validation", "never", "--tls.default-type", "static"])
    rnd = random.Random(42)  # fixed demand: only the scenario seed (SUMO's --seed) changes between episodes
    trips = []
    for k in range(int(1.5 * EPISODE_SECONDS)):  # a trip every 0.6 s: the grid fills up, queues remain at the end
        src = rnd.choice(fringe_in)
        dst = rnd.choice([e for e in fringe_out if e[0] != src[0]])  # leave by another side: alternative routes
        trips.append(f'<trip id="t{k}" depart="{0.6 * k:.1f}" from="{src}" to="{dst}" departLane="best" departSpeed="max"/>')
    (tmp / "grid.trips.xml").write_text("<routes>\n" + "\n".join(trips) + "\n</routes>\n")
    (tmp / "grid.sumocfg").write_text('<configuration><input><net-file value="grid.net.xml"/>'
                                      '<route-files value="grid.trips.xml"/></input></configuration>\n')
    cfg = tmp / "grid.toml"
    cfg.write_text(f'[scenario]\nkind = "files"\nsumocfg = "grid.sumocfg"\ntls_id = "J11"\n'
                   f'episode_seconds = {EPISODE_SECONDS}\n\n[env]\nobservation = "vector"\n')
    return cfg


def run_evaluate(cfg: Path, controller: str, first_seed: int, episodes: int, hash_seed: str, out: Path) -> dict:
    """launch/evaluate.py in a fresh process; the row of the last episode (seed SEED_B)."""
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    cmd = [sys.executable, str(ROOT / "launch" / "evaluate.py"), "--config", str(cfg), "--controller", controller,
           "--episodes", str(episodes), "--seed", str(first_seed), "--json", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    row = json.loads(out.read_text())[-1]
    assert row["seed"] == SEED_B
    return row


@pytest.mark.parametrize("controller", ["max-pressure", "actuated"])
def test_seed_alone_equals_seed_after_another_under_any_hash_seed(tmp_path, controller):
    cfg = grid_with_trips(tmp_path)
    runs = {(h, mode): (SEED_B, 1) if mode == "alone" else (SEED_A, 2) for h in ("0", "7") for mode in ("alone", "after")}
    with ThreadPoolExecutor(max_workers=2) as pool:  # two cores: two SUMO processes at a time
        futures = {key: pool.submit(run_evaluate, cfg, controller, first, episodes, key[0],
                                    tmp_path / f"{key[0]}_{key[1]}.json")
                   for key, (first, episodes) in runs.items()}
        rows = {key: f.result() for key, f in futures.items()}
    reference = rows[("0", "alone")]
    assert reference["vehicles_unfinished"] + reference["vehicles_pending"] > 0, \
        "the demand must leave vehicles in the network at the end, or the test checks too little"
    assert not reference.get("sim_error"), reference["sim_error"]
    differ = {f"PYTHONHASHSEED={h}, {mode}": {k: (reference[k], row[k]) for k in reference if row.get(k) != reference[k]}
              for (h, mode), row in rows.items()}
    differ = {run: d for run, d in differ.items() if d}
    assert not differ, f"seed {SEED_B} ({controller}) depends on what ran before it or on the hash seed: {differ}"
