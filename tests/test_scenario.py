"""Scenario: the paper's seeded demand and network, and the checks on a user's files."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from dist_tlc.config import ScenarioConfig, load_config
from dist_tlc.env.phases import green_phases
from dist_tlc.scenario import ScenarioError, load_scenario
from dist_tlc.scenario import paper
from dist_tlc.scenario.netconvert import run_netconvert

ARMS = {"N": (0, 150), "S": (0, -150), "E": (150, 0), "W": (-150, 0)}
# arm -> (through, right, left) exit arm, for traffic driving on the right
TURNS = {"N": ("S", "W", "E"), "S": ("N", "E", "W"), "E": ("W", "N", "S"), "W": ("E", "S", "N")}


def netconvert(tmp: Path, centre_type: str, lanes: int = 1, connections: str = "", *extra: str) -> Path:
    """A 4-arm junction from plain XML; centre_type 'priority' gives one without a traffic light."""
    nodes = [f'<node id="C" x="0" y="0" type="{centre_type}"/>']
    nodes += [f'<node id="{a}" x="{x}" y="{y}" type="priority"/>' for a, (x, y) in ARMS.items()]
    edges = [f'<edge id="{a}2{b}" from="{a}" to="{b}" numLanes="{lanes}" speed="13.89"/>'
             for arm in ARMS for a, b in ((arm, "C"), ("C", arm))]
    (tmp / "j.nod.xml").write_text("<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    (tmp / "j.edg.xml").write_text("<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    out = tmp / "j.net.xml"
    args = ["-n", str(tmp / "j.nod.xml"), "-e", str(tmp / "j.edg.xml"), "-o", str(out),
            "--no-turnarounds", "true", "--xml-validation", "never", *extra]
    if connections:
        (tmp / "j.con.xml").write_text(connections)
        args += ["-x", str(tmp / "j.con.xml")]
    run_netconvert(args)
    return out


def files_cfg(**kw) -> ScenarioConfig:
    return ScenarioConfig(kind="files", **kw)


# ------------------------------------------------------------------ paper scenario
def test_paper_arrivals_are_deterministic_per_seed_and_differ_across_seeds():
    a = paper.paper_arrivals(7, 1000, 0.1)
    assert a == paper.paper_arrivals(7, 1000, 0.1)
    assert a != paper.paper_arrivals(8, 1000, 0.1)
    times = [t for t, _ in a]
    assert all(0 <= t < 1000 for t in times) and times == sorted(times), "SUMO wants departures in order"


def test_paper_arrival_rate_matches_the_configured_probability():
    seconds, rate = 20000, 0.1
    arrivals = paper.paper_arrivals(3, seconds, rate)
    for route in paper.DEMANDS["symmetric"]:
        n = sum(1 for _, r in arrivals if r == route)
        sd = np.sqrt(seconds * rate * (1 - rate))
        assert abs(n - seconds * rate) < 5 * sd, (route, n)  # a Bernoulli count: 5 sigma
    per_second = np.bincount([t for t, r in arrivals if r == "NS"], minlength=seconds)
    assert per_second.max() == 1, "at most one vehicle per direction and second"


def test_ns_only_has_no_east_west_routes(tmp_path):
    arrivals = paper.paper_arrivals(1, 2000, 0.2, "ns_only")
    assert {r for _, r in arrivals} == {"NS", "SN"}
    text = paper.write_paper_routes(tmp_path / "r.rou.xml", 1, 2000, 0.2, "ns_only").read_text()
    vehicles = ET.fromstring(text).findall("vehicle")
    assert len(vehicles) == len(arrivals) and {v.get("route") for v in vehicles} == {"NS", "SN"}


def test_build_paper_network_regenerates_the_shipped_file(tmp_path):
    built = paper.build_paper_network(tmp_path / "paper.net.xml")
    strip = lambda text: re.sub(r"<!--.*?-->", "", text, count=1, flags=re.S)  # noqa: E731  the netconvert header
    assert strip(built.read_text()) == strip(paper.PAPER_NET.read_text())


def test_paper_scenario_routes_come_from_the_seed(tmp_path):
    sc = load_scenario(ScenarioConfig(episode_seconds=300))
    assert sc.net_file == paper.PAPER_NET and sc.tls_id == paper.TLS_ID
    r1 = sc.routes_for_seed(5, tmp_path)[0].read_text()
    assert r1 == sc.routes_for_seed(5, tmp_path)[0].read_text() != sc.routes_for_seed(6, tmp_path)[0].read_text()


# ------------------------------------------------------------------ a user's files
def test_missing_network_names_the_file(tmp_path):
    with pytest.raises(ScenarioError, match="absent.net.xml"):
        load_scenario(files_cfg(net_file=str(tmp_path / "absent.net.xml"), route_file=str(tmp_path / "r.rou.xml")))


def test_missing_route_file_names_the_file(tmp_path):
    with pytest.raises(ScenarioError, match="absent.rou.xml"):
        load_scenario(files_cfg(net_file=str(paper.PAPER_NET), route_file=str(tmp_path / "absent.rou.xml")))


def test_malformed_xml_names_the_file(tmp_path):
    bad = tmp_path / "broken.net.xml"
    bad.write_text("<net><edge id='a'></net>")
    routes = paper.write_paper_routes(tmp_path / "r.rou.xml", 0, 10, 0.1)
    with pytest.raises(ScenarioError, match="broken.net.xml.*not well-formed"):
        load_scenario(files_cfg(net_file=str(bad), route_file=str(routes)))


def test_network_without_traffic_light_names_the_file(tmp_path):
    net = netconvert(tmp_path, "priority")
    routes = paper.write_paper_routes(tmp_path / "r.rou.xml", 0, 10, 0.1)  # same edge ids as the paper net
    with pytest.raises(ScenarioError, match=r"j\.net\.xml has no traffic light"):
        load_scenario(files_cfg(net_file=str(net), route_file=str(routes)))


def test_routes_over_unknown_edges_name_the_route_file(tmp_path):
    routes = tmp_path / "other.rou.xml"
    routes.write_text('<routes><route id="r" edges="N2C X2Y"/><trip id="t" depart="0" from="A1" to="C2S"/></routes>')
    with pytest.raises(ScenarioError, match=r"other\.rou\.xml uses edges.*'A1', 'X2Y'"):
        load_scenario(files_cfg(net_file=str(paper.PAPER_NET), route_file=str(routes)))


def test_sumocfg_pointing_at_a_missing_net_names_both(tmp_path):
    paper.write_paper_routes(tmp_path / "r.rou.xml", 0, 10, 0.1)
    cfg_file = tmp_path / "s.sumocfg"
    cfg_file.write_text('<configuration><input><net-file value="gone.net.xml"/>'
                        '<route-files value="r.rou.xml"/></input></configuration>')
    with pytest.raises(ScenarioError, match=r"gone\.net\.xml") as err:
        load_scenario(files_cfg(sumocfg=str(cfg_file)))
    assert "s.sumocfg" in str(err.value)


def test_several_traffic_lights_need_tls_id(tmp_path):
    net = ET.parse(paper.PAPER_NET).getroot()
    twin = ET.fromstring(ET.tostring(net.find("tlLogic")))
    twin.set("id", "C2")
    net.append(twin)
    path = tmp_path / "two.net.xml"
    ET.ElementTree(net).write(path)
    routes = paper.write_paper_routes(tmp_path / "r.rou.xml", 0, 10, 0.1)
    with pytest.raises(ScenarioError, match="scenario.tls_id"):
        load_scenario(files_cfg(net_file=str(path), route_file=str(routes)))
    assert load_scenario(files_cfg(net_file=str(path), route_file=str(routes), tls_id="C2")).tls_id == "C2"


def left_turn_junction(tmp: Path) -> Path:
    """2 lanes per arm, the left lane for left turns only: netconvert gives protected left phases."""
    rows = []
    for arm, (through, right, left) in TURNS.items():
        rows += [f'<connection from="{arm}2C" to="C2{right}" fromLane="0" toLane="0"/>',
                 f'<connection from="{arm}2C" to="C2{through}" fromLane="0" toLane="0"/>',
                 f'<connection from="{arm}2C" to="C2{left}" fromLane="1" toLane="1"/>']
    net = netconvert(tmp, "traffic_light", 2, "<connections>\n" + "\n".join(rows) + "\n</connections>\n",
                     "--tls.default-type", "static")
    flows = [f'<flow id="{a}{b}" from="{a}2C" to="C2{b}" begin="0" end="3600" probability="0.06"/>'
             for a, exits in TURNS.items() for b in exits]
    (tmp / "j.rou.xml").write_text("<routes>\n" + "\n".join(flows) + "\n</routes>\n")
    sumocfg = tmp / "j.sumocfg"
    sumocfg.write_text('<configuration>\n  <input>\n    <net-file value="j.net.xml"/>\n'
                       '    <route-files value="j.rou.xml"/>\n  </input>\n</configuration>\n')
    return sumocfg


@pytest.mark.sumo
def test_user_left_turn_junction_runs_through_make_env(tmp_path):
    from dist_tlc.env import make_signal_env
    from dist_tlc.scenario import signal_layout

    sumocfg = left_turn_junction(tmp_path)
    tls = ET.parse(tmp_path / "j.net.xml").getroot().find("tlLogic")
    greens = green_phases([p.get("state") for p in tls.iter("phase")])
    assert len(greens) > 2, greens
    cfg_file = tmp_path / "user.toml"  # a relative sumocfg resolves against the config file
    cfg_file.write_text('[scenario]\nkind = "files"\nsumocfg = "j.sumocfg"\nepisode_seconds = 150\n')
    cfg = load_config(cfg_file)
    rng = np.random.default_rng(0)
    with make_signal_env(cfg) as env:
        assert env.n_actions == len(greens) and env.greens == greens
        assert len(env.incoming) == 8
        # the learner builds its network from the XML alone: it must agree with libsumo
        assert signal_layout(load_scenario(cfg.scenario)) == (env.greens, env.incoming)
        obs, info = env.reset(seed=0)
        assert obs.shape == (cfg.env.frame_stack, cfg.env.frame_size, cfg.env.frame_size)
        steps, shown = 0, set()
        while "episode_metrics" not in info:
            obs, _, _, _, info = env.step(int(rng.integers(env.n_actions)))
            shown.add(info["green"])
            steps += 1
    assert steps == 150 // cfg.env.delta_t
    assert shown == set(range(len(greens))), "every green phase, left turns included, was reached"
    assert info["episode_metrics"]["vehicles_finished"] > 0


@pytest.mark.sumo
def test_paper_signal_layout_from_xml_matches_libsumo():
    from dist_tlc.config import Config
    from dist_tlc.env import make_signal_env
    from dist_tlc.policy import policy_spec
    from dist_tlc.scenario import signal_layout
    cfg = Config()
    with make_signal_env(cfg) as env:
        assert signal_layout(load_scenario(cfg.scenario)) == (env.greens, env.incoming)
        assert policy_spec(cfg) == (env.observation_space.shape, env.n_actions)
