"""The shipped multi-signal scenarios (launch/build_networks.py, docs/networks.md): the committed
files are what the build script writes, and they have the signals, lanes, turns and demand the
docs say."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

import pytest
from helpers import load_launch_script

from dist_tlc.config import load_config
from dist_tlc.scenario import load_scenario

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parent.parent
NETS = ROOT / "configs" / "nets"
SIGNALS = {"grid4x4": 16, "arterial5": 5, "grid4x4_peak": 16, "grid2x2": 4}


def config(name: str) -> Path:
    return ROOT / "configs" / f"{name}_baselines.toml"


@pytest.fixture(scope="module")
def build_script():
    return load_launch_script("build_networks")


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory, build_script) -> Path:
    """Every scenario built anew (netgenerate / netconvert / randomTrips.py: a few seconds)."""
    out = tmp_path_factory.mktemp("nets")
    for name in SIGNALS:
        build_script.build(name, out)
    return out


def _net_summary(path: Path) -> dict:
    """What the simulation depends on, not the tools' formatting (comments, attribute order, the
    generation date): junctions, edges and lanes, connections, signal programs."""
    root = ET.parse(path).getroot()
    keep = lambda el, *names: tuple(el.get(n) for n in names)  # noqa: E731
    junctions = sorted(keep(j, "id", "type", "x", "y") for j in root.iter("junction") if j.get("type") != "internal")
    edges = sorted(keep(e, "id", "from", "to", "priority")
                   + tuple(keep(l, "id", "speed", "length", "allow", "disallow") for l in e.iter("lane"))
                   for e in root.iter("edge") if e.get("function") != "internal")
    conns = sorted(keep(c, "from", "to", "fromLane", "toLane", "tl", "linkIndex", "dir", "state")
                   for c in root.iter("connection") if not c.get("from", "").startswith(":"))
    logics = sorted(keep(t, "id", "type", "programID", "offset")
                    + tuple(keep(p, "duration", "state", "minDur", "maxDur") for p in t.iter("phase"))
                    for t in root.iter("tlLogic"))
    return {"junctions": junctions, "edges": edges, "connections": conns, "tlLogics": logics}


def _flows(path: Path) -> list[dict]:
    return [dict(f.attrib) for f in ET.parse(path).getroot().iter("flow")]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SIGNALS))
def test_shipped_files_are_what_the_build_script_writes(fresh: Path, name: str) -> None:
    shipped, built = NETS / name, fresh / name
    assert sorted(p.name for p in shipped.iterdir()) == sorted(p.name for p in built.iterdir())
    net, rou, cfg = f"{name}.net.xml", f"{name}.rou.xml", f"{name}.sumocfg"
    hint = f"rerun python launch/build_networks.py --only {name}"
    shipped_net, built_net = _net_summary(shipped / net), _net_summary(built / net)
    for part in shipped_net:
        assert shipped_net[part] == built_net[part], f"{shipped / net}: {part} differ; {hint}"
    assert _flows(shipped / rou) == _flows(built / rou), f"{shipped / rou}: {hint}"
    assert (shipped / cfg).read_text() == (built / cfg).read_text(), f"{shipped / cfg}: {hint}"


@pytest.mark.parametrize("name, n", list(SIGNALS.items()))
def test_every_signal_is_controlled(name: str, n: int) -> None:
    scenario = load_scenario(load_config(config(name)).scenario)  # also checks every flow is routable
    assert len(scenario.tls_ids) == n, scenario.tls_ids


def _approaches(net: Path) -> tuple[dict, dict, dict]:
    """(tls -> incoming edge -> its connections, edge -> lane count, tls -> green states)."""
    root = ET.parse(net).getroot()
    lanes = {e.get("id"): len(e.findall("lane")) for e in root.iter("edge") if e.get("function") != "internal"}
    approaches: dict = defaultdict(lambda: defaultdict(list))
    for c in root.iter("connection"):
        if c.get("tl"):
            approaches[c.get("tl")][c.get("from")].append(c)
    greens = {t.get("id"): [p.get("state") for p in t.iter("phase") if "G" in p.get("state")] for t in root.iter("tlLogic")}
    return approaches, lanes, greens


@pytest.mark.parametrize("name", ["grid4x4", "grid4x4_peak"])
def test_grid_has_two_lanes_per_approach_and_turns(name: str) -> None:
    approaches, lanes, greens = _approaches(NETS / name / f"{name}.net.xml")
    assert len(approaches) == 16
    for tls, by_edge in approaches.items():
        assert len(by_edge) == 4, f"{tls}: every signal has four approaches (fringe roads attached)"
        for edge, conns in by_edge.items():
            assert lanes[edge] == 2, f"{edge}: 2 lanes per approach"
            dirs = {(c.get("dir"), c.get("fromLane")) for c in conns}
            assert ("r", "0") in dirs and ("l", "1") in dirs, f"{edge}: right turns from the right lane, lefts from the left"
            assert {("s", "0"), ("s", "1")} <= dirs, f"{edge}: through traffic on both lanes"
            for c in conns:  # every movement, left turns included, gets a green (lefts: permissive 'g')
                i = int(c.get("linkIndex"))
                assert any(g[i] in "Gg" for g in greens[tls]), f"{tls} link {i} ({c.get('dir')}) never green"
            lefts = [int(c.get("linkIndex")) for c in conns if c.get("dir") == "l"]
            assert all(g[i] in "gr" for g in greens[tls] for i in lefts), "lefts are permissive (yield), documented"


def test_arterial_main_road_two_lanes_side_streets_one() -> None:
    approaches, lanes, _ = _approaches(NETS / "arterial5" / "arterial5.net.xml")
    assert sorted(approaches) == [f"J{i}" for i in range(5)]
    for tls, by_edge in approaches.items():
        counts = sorted(lanes[e] for e in by_edge)
        assert counts == [1, 1, 2, 2], f"{tls}: two 2-lane main-road approaches, two 1-lane side streets"
    flows = _flows(NETS / "arterial5" / "arterial5.rou.xml")
    rate = load_launch_script("build_networks").flow_rate
    main = sum(rate(f) for f in flows if f["from"] in ("WJ0", "EJ4"))
    side = sum(rate(f) for f in flows if f["from"] not in ("WJ0", "EJ4"))
    assert main / 2 > 5 * side / 10, "each main-road entry carries far more than a side-street entry"


def test_grid2x2_has_one_lane_per_approach() -> None:
    approaches, lanes, _ = _approaches(NETS / "grid2x2" / "grid2x2.net.xml")
    assert len(approaches) == 4
    assert all(lanes[e] == 1 and len(by_edge) == 4 for by_edge in approaches.values() for e in by_edge)


def test_demand_is_poisson_flows_between_fringe_edges(build_script) -> None:
    for name in SIGNALS:
        root = ET.parse(NETS / name / f"{name}.net.xml").getroot()
        degree: dict = defaultdict(set)  # junction -> the junctions a road joins it to
        for e in root.iter("edge"):
            if e.get("function") != "internal":
                degree[e.get("from")].add(e.get("to"))
                degree[e.get("to")].add(e.get("from"))
        ends = {e.get("id"): (e.get("from"), e.get("to")) for e in root.iter("edge") if e.get("function") != "internal"}
        flows = _flows(NETS / name / f"{name}.rou.xml")
        assert flows
        for f in flows:
            assert f["period"].startswith("exp("), f"{name} {f['id']}: a Poisson flow, drawn per --seed"
            assert len(degree[ends[f["from"]][0]]) == 1 and len(degree[ends[f["to"]][1]]) == 1, \
                f"{name} {f['id']}: from a fringe edge to a fringe edge"


def test_peak_demand_rises_and_falls_within_the_morning_window(build_script) -> None:
    per_interval: dict = defaultdict(float)
    for f in _flows(NETS / "grid4x4_peak" / "grid4x4_peak.rou.xml"):
        per_interval[(float(f["begin"]), float(f["end"]))] += build_script.flow_rate(f)
    intervals = sorted(per_interval)
    assert len(intervals) == 5
    assert intervals[0][0] == 25200 and intervals[-1][1] == 28800
    assert all(a[1] == b[0] for a, b in zip(intervals, intervals[1:])), "contiguous intervals"
    rates = [per_interval[k] for k in intervals]
    assert rates[2] > rates[1] > rates[0] and rates[2] > rates[3] > rates[4], rates
    assert rates[2] == pytest.approx(2 * rates[0], rel=0.01), "the peak is twice the shoulders"
    scenario = load_scenario(load_config(config("grid4x4_peak")).scenario)
    assert (scenario.begin, scenario.end) == (25200, 28800), "the episode window comes from the sumocfg"


def test_episode_seeds_draw_different_departures() -> None:
    """NetworkEnv starts SUMO with --seed SEED: the Poisson flows give other arrivals per seed."""
    from dist_tlc.env import make_network_env

    cfg = load_config(config("grid2x2"), overrides={"scenario.episode_seconds": 100})
    seen = []
    with make_network_env(cfg, program="network") as env:
        assert env.n_agents == 4
        for seed in (0, 0, 1):
            _, info = env.reset(seed=seed)
            while "episode_metrics" not in info:
                _, _, _, _, info = env.step(None)
            ep = info["episode_metrics"]
            seen.append((ep["vehicles_finished"], ep["vehicles_unfinished"], round(ep["mean_waiting_time"], 6),
                         round(ep["mean_time_loss"], 6)))
    assert seen[0][0] + seen[0][1] > 5, "vehicles are inserted within 100 s"
    assert seen[0] == seen[1], "one seed, one episode"
    assert seen[0] != seen[2], "another seed, other arrivals"
