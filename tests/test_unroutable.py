"""Trips SUMO cannot route are found when the scenario loads, not as "has no valid route" at reset."""
from __future__ import annotations

import logging
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from dist_tlc.config import ScenarioConfig
from dist_tlc.scenario import ScenarioError, load_scenario
from dist_tlc.scenario.netconvert import netconvert_binary, run_netconvert

ARMS = {"N": (0, 150), "S": (0, -150), "E": (150, 0), "W": (-150, 0)}


def two_part_network(tmp: Path) -> Path:
    """A signalised 4-arm junction C, a bus-only road B2N feeding its north arm, and a road P2Q/Q2P
    1 km away that no road joins to the junction."""
    nodes = ['<node id="C" x="0" y="0" type="traffic_light"/>', '<node id="B" x="0" y="300" type="priority"/>',
             '<node id="P" x="1000" y="0" type="priority"/>', '<node id="Q" x="1200" y="0" type="priority"/>']
    nodes += [f'<node id="{a}" x="{x}" y="{y}" type="priority"/>' for a, (x, y) in ARMS.items()]
    edges = [f'<edge id="{a}2{b}" from="{a}" to="{b}" numLanes="1" speed="13.89"/>'
             for arm in ARMS for a, b in ((arm, "C"), ("C", arm))]
    edges += ['<edge id="B2N" from="B" to="N" numLanes="1" speed="13.89" allow="bus"/>',
              '<edge id="P2Q" from="P" to="Q" numLanes="1" speed="13.89"/>',
              '<edge id="Q2P" from="Q" to="P" numLanes="1" speed="13.89"/>']
    (tmp / "two.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    (tmp / "two.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    out = tmp / "two.net.xml"
    run_netconvert(["-n", str(tmp / "two.nod.xml"), "-e", str(tmp / "two.edg.xml"), "-o", str(out),
                    "--no-turnarounds", "true", "--xml-validation", "never"])
    return out


ROUTABLE = ['<trip id="ns{i}" depart="{t}" from="N2C" to="C2S"/>', '<trip id="we{i}" depart="{t}" from="W2C" to="C2E"/>',
            '<trip id="es{i}" depart="{t}" from="E2C" to="C2S"/>']


def routes(tmp: Path, extra: list[str], name: str = "demand.rou.xml", n: int = 20) -> Path:
    """n of each ROUTABLE trip, 3 s apart, and `extra`; vehicles sorted by departure as SUMO wants
    (it skips, with a warning only, a vehicle that departs before the one read before it)."""
    def depart(row: str) -> float:
        m = re.search(r'(?:depart|begin)="([0-9.]+)"', row)
        return float(m.group(1)) if m else -1.0  # vTypes and routes first
    rows = ['<vType id="bus" vClass="bus"/>'] + [r.format(i=i, t=3 * i) for i in range(n) for r in ROUTABLE]
    path = tmp / name
    path.write_text("<routes>\n" + "\n".join(sorted(rows + extra, key=depart)) + "\n</routes>\n")
    return path


def cfg_for(net: Path, rou: Path, **kw) -> ScenarioConfig:
    return ScenarioConfig(kind="files", net_file=str(net), route_file=str(rou), tls_id="C", episode_seconds=150, **kw)


def test_trip_across_disconnected_parts_is_one_clear_error(tmp_path):
    net = two_part_network(tmp_path)
    rou = routes(tmp_path, ['<trip id="lost" depart="5" from="N2C" to="P2Q"/>',
                            '<trip id="lost2" depart="6" from="Q2P" to="C2W"/>'])
    with pytest.raises(ScenarioError) as err:
        load_scenario(cfg_for(net, rou))
    msg = str(err.value)
    assert str(rou) in msg and "2 of 62" in msg, msg
    assert "'lost' (from 'N2C' to 'P2Q', passenger)" in msg and "'lost2'" in msg, msg
    assert "scenario.skip_unroutable" in msg


def test_lane_permissions_decide_per_vehicle_class(tmp_path):
    net = two_part_network(tmp_path)
    ok = routes(tmp_path, ['<trip id="bus0" type="bus" depart="5" from="B2N" to="C2S"/>'], "bus.rou.xml")
    assert load_scenario(cfg_for(net, ok)).route_files == [ok.resolve()]
    car = routes(tmp_path, ['<trip id="car0" depart="5" from="B2N" to="C2S"/>'], "car.rou.xml")
    with pytest.raises(ScenarioError, match=r"1 of 61 .*'car0' \(from 'B2N' to 'C2S', passenger\)"):
        load_scenario(cfg_for(net, car))


def test_flows_vias_and_explicit_routes_are_checked(tmp_path):
    net = two_part_network(tmp_path)
    extra = ['<route id="good" edges="N2C C2S"/>', '<route id="gap" edges="N2C C2S P2Q"/>',
             '<flow id="f_ok" from="E2C" to="C2N" begin="0" end="100" period="20"/>',
             '<flow id="f_via" from="E2C" to="C2N" via="P2Q" begin="0" end="100" period="20"/>',
             '<flow id="f_route" route="gap" begin="0" end="100" period="20"/>',
             '<vehicle id="v_ok" depart="1" route="good"/>',
             '<vehicle id="v_nested" depart="2"><route edges="W2C C2E Q2P"/></vehicle>',
             '<trip id="junction_trip" depart="3" fromJunction="N" toJunction="S"/>']  # not judged: SUMO's option
    rou = routes(tmp_path, extra, n=1)
    with pytest.raises(ScenarioError) as err:
        load_scenario(cfg_for(net, rou))
    msg = str(err.value)
    assert "3 of 8" in msg, msg
    for bad in ("'f_via'", "'f_route'", "'v_nested'"):
        assert bad in msg, (bad, msg)
    for good in ("'f_ok'", "'v_ok'", "'junction_trip'"):
        assert good not in msg, (good, msg)


def test_routable_file_passes_unchanged(tmp_path):
    net = two_part_network(tmp_path)
    rou = routes(tmp_path, [])
    before = rou.read_text()
    for skip in (False, True):
        assert load_scenario(cfg_for(net, rou, skip_unroutable=skip)).route_files == [rou.resolve()]
    assert rou.read_text() == before


def test_skip_unroutable_drops_them_with_one_warning(tmp_path, caplog):
    net = two_part_network(tmp_path)
    rou = routes(tmp_path, ['<trip id="lost" depart="5" from="N2C" to="P2Q"/>'])
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        sc = load_scenario(cfg_for(net, rou, skip_unroutable=True))
    warnings = [r for r in caplog.records if r.name == "dist_tlc.scenario"]
    assert len(warnings) == 1 and "dropped 1 of 61" in warnings[0].getMessage() and "'lost'" in warnings[0].getMessage()
    (filtered,) = sc.route_files
    assert filtered != rou.resolve() and "lost" in rou.read_text(), "the user's file is left as it is"
    ids = [el.get("id") for el in ET.parse(filtered).getroot()]
    assert "lost" not in ids and len(ids) == 61, "the vType and the 60 routable trips stay"
    again = load_scenario(cfg_for(net, rou, skip_unroutable=True))  # e.g. a second actor process
    assert again.route_files == [filtered]
    assert load_scenario(cfg_for(net, filtered)).route_files == [filtered], "the copy passes the check"


@pytest.mark.sumo
def test_duarouter_agrees_on_random_trips(tmp_path):
    """SUMO's own router is the reference: the same trips are unroutable for it and for the loader."""
    import random

    net = two_part_network(tmp_path)
    edges = [e.get("id") for e in ET.parse(net).getroot().iter("edge") if e.get("function") != "internal"]
    rnd = random.Random(1)
    rows = ['<vType id="bus" vClass="bus"/>', '<vType id="bike" vClass="bicycle"/>']
    rows += [f'<trip id="t{i}" type="{rnd.choice(["DEFAULT_VEHTYPE", "bus", "bike"])}" depart="{i}" '
             f'from="{rnd.choice(edges)}" to="{rnd.choice(edges)}"/>' for i in range(300)]
    trips = tmp_path / "random.rou.xml"
    trips.write_text("<routes>\n" + "\n".join(rows) + "\n</routes>\n")
    duarouter = str(Path(netconvert_binary()).with_name("duarouter"))
    out = tmp_path / "routed.rou.xml"
    subprocess.run([duarouter, "-n", str(net), "-r", str(trips), "-o", str(out), "--ignore-errors",
                    "--no-warnings", "--no-step-log", "--repair", "false"], check=True, capture_output=True)
    routed = {v.get("id") for v in ET.parse(out).getroot().iter("vehicle")}
    sc = load_scenario(cfg_for(net, trips, skip_unroutable=True))
    kept = {el.get("id") for el in ET.parse(sc.route_files[0]).getroot() if el.tag == "trip"}
    assert 0 < len(kept) < 300 and kept == routed


@pytest.mark.sumo
def test_skip_unroutable_episode_runs_to_the_end(tmp_path):
    from dist_tlc.config import Config
    from dist_tlc.env import make_signal_env

    net = two_part_network(tmp_path)
    rou = routes(tmp_path, ['<trip id="lost" depart="5" from="N2C" to="P2Q"/>'])
    cfg = Config(scenario=cfg_for(net, rou, skip_unroutable=True))
    cfg.env.observation = "vector"
    with make_signal_env(cfg) as env:
        obs, info = env.reset(seed=0)
        truncated = False
        while not truncated:
            obs, _, _, truncated, info = env.step(0)
    episode = info["episode_metrics"]
    assert "sim_error" not in info and info["sim_time"] >= 150
    assert episode["vehicles_finished"] > 0
