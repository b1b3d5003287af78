"""The real-city suite (launch/build_cities.py, docs/networks.md "Real cities"): every config of it
loads, its env starts and steps one decision on the real libsumo, each signal has one program
(the one the agents and the network-program baseline share), and the build is deterministic."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from helpers import load_launch_script

from dist_tlc.config import load_config
from dist_tlc.scenario import load_scenario

pytestmark = pytest.mark.sumo

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
CITIES = ["fkk_in", "drt_district", "bs3d", "a10kw", "fokr_bs"]
HELD_OUT = {"a10kw", "fokr_bs"}
SIGNALS = {"fkk_in": 2, "drt_district": 9, "bs3d": 1, "a10kw": 2, "fokr_bs": 1}
BEGIN = {"fokr_bs": 54000}  # 15:00, the hour its vehicles were measured; the others 07:00
MEASURED = {"fokr_bs"}  # demand from measured trips, not randomTrips' peak profile


def test_a_link_index_without_a_lane_gets_no_stop_bar():
    """fkk_in's programs have link indices no connection uses (getControlledLinks gives [] there,
    the env's link_in ''): the camera drew a bar per index and failed on the lane ''."""
    from dist_tlc.camera import Camera, RoadGeometry, SIGNAL_LEVEL, stop_bars_for_lanes

    ends = {"S_0": (np.array([0.0, -10.0]), np.array([0.0, 1.0]), 3.0)}
    bars = stop_bars_for_lanes(ends, ["S_0", "", "S_0"])
    assert [len(b) for b in bars] == [4, 0, 4]
    cam = Camera(RoadGeometry((0.0, 0.0), [], np.zeros((0, 2)), bars), 100.0, 128)
    frame = cam._background_for("GrG")
    assert (frame == SIGNAL_LEVEL["G"]).any()
    assert np.array_equal(cam._background_for("GGG"), frame), "the unused index draws nothing"


@pytest.fixture(scope="module")
def build_script():
    return load_launch_script("build_cities")


def test_the_script_builds_these_cities(build_script):
    assert list(build_script.CITIES) == CITIES
    assert set(build_script.HELD_OUT) == HELD_OUT


@pytest.mark.parametrize("config", [f"{kind}_{c}" if kind != "baselines" else f"{c}_baselines"
                                    for c in CITIES for kind in ("baselines", "a3c", "apex")])
def test_every_city_config_starts_and_steps_one_decision(config: str) -> None:
    from dist_tlc.env import make_network_env

    name = next(c for c in CITIES if c in config)
    # the window is the sumocfg's hour; one decision needs only delta_t of it
    begin = BEGIN.get(name, 25200)
    cfg = load_config(CONFIGS / f"{config}.toml", overrides={"scenario.end": begin + 2 * 5})
    assert cfg.scenario.tls_ids == "all" and cfg.scenario.sumocfg.endswith(f"nets/{name}/{name}.sumocfg")
    # the agents' configs carry the real-city settings (launch/build_cities.py, CITY_ENV)
    assert cfg.env.observation == ("vector" if "baselines" in config else "traffic")
    if "baselines" not in config:
        assert cfg.env.max_red_by == "lane" and cfg.env.pending_weight > 0
        assert cfg.warm_start.teacher == "best" and cfg.warm_start.keep_weight > 0
        assert cfg.warm_start.keep_rearm == 0, "no city config re-arms its anchor (docs/results_cities.md, 'The re-arm')"
    with make_network_env(cfg) as env:
        assert env.n_agents == SIGNALS[name]
        assert env.begin == begin
        obs, info = env.reset(seed=1000000)
        assert np.isfinite(obs).all()
        actions = np.argmax(info["action_mask"], axis=1)  # each signal's first green
        obs, rewards, terminated, truncated, info = env.step(actions)
        assert obs.shape[0] == SIGNALS[name] and np.isfinite(rewards).all() and not terminated


def test_maximal_greens_are_the_actions_of_the_agent_its_checkpoint_and_sumos_actuated(tmp_path: Path) -> None:
    """drt_district: 20 of its 43 greens are sub-phases of another (joinedS_2 has 8, 4 of them the
    5-s tails of the others). env.greens = 'maximal' leaves them out for every controller alike: the
    file-only layout, the env libsumo reads and SUMO's actuated program agree, and a checkpoint
    trained so is evaluated with its own greens under a config that keeps them all."""
    import torch

    from dist_tlc.env import make_network_env
    from dist_tlc.env.control import actuated_file
    from dist_tlc.policy import CheckpointController, build_policy, network_spec
    from dist_tlc.scenario import network_layout

    base = load_config(CONFIGS / "apex_drt_district.toml", overrides={"scenario.end": 25200 + 2 * 5})
    cfg = load_config(CONFIGS / "apex_drt_district.toml", overrides={"scenario.end": 25200 + 2 * 5,
                                                                     "env.greens": "maximal"})
    scenario = load_scenario(cfg.scenario)
    every, maximal = network_layout(scenario), network_layout(scenario, "maximal")
    assert sum(len(g) for g, _ in every.values()) == 43 and sum(len(g) for g, _ in maximal.values()) == 23
    joined = next(t for t in every if t == "joinedS_2")
    assert len(every[joined][0]) == 8 and len(maximal[joined][0]) == 4
    assert set(maximal[joined][0]) <= set(every[joined][0])
    with make_network_env(cfg) as env:
        assert {s.tls_id: s.greens for s in env.signals} == {t: g for t, (g, _) in maximal.items()}
        assert env.n_actions == max(len(g) for g, _ in maximal.values())
        assert env.action_mask.sum(axis=1).tolist() == [len(maximal[s.tls_id][0]) for s in env.signals]
    program = ET.parse(actuated_file(tmp_path, scenario, cfg.env)).getroot()
    shown = {t.get("id"): [p.get("state") for p in t.iter("phase") if "y" not in p.get("state")
                          and any(c in "Gg" for c in p.get("state"))] for t in program.iter("tlLogic")}
    assert {t: sorted(set(g)) for t, g in shown.items()} == {t: sorted(g) for t, (g, _) in maximal.items()}
    # a checkpoint of the maximal greens, evaluated under the config with all of them: its own greens
    _, mask = network_spec(cfg)
    model = build_policy(cfg)
    path = tmp_path / "best.pt"
    torch.save({"model": model.state_dict(), "config": cfg.to_toml(), "counters": {"updates": 0}}, path)
    controller = CheckpointController(str(path), base)
    assert controller.env_config.greens == "maximal" and base.env.greens == "all"
    assert mask.shape[1] == 4 and network_spec(base)[1].shape[1] == 8


@pytest.mark.parametrize("greens,note", [("all", True), ("maximal", False)])
def test_evaluate_names_the_sub_phases_a_baseline_would_cycle_through(capsys, greens, note):
    from dist_tlc.commands import cli
    rc = cli.main(["evaluate", "--config", str(CONFIGS / "fokr_bs_baselines.toml"), "--controller", "fixed-time",
                   "--episodes", "1", "--set", "scenario.end=54010", "--set", f'env.greens="{greens}"'])
    err = capsys.readouterr().err
    assert rc == 0, err[-2000:]
    assert ("2 of the network's 6 greens are sub-phases of another green" in err) == note, err[-2000:]


@pytest.mark.parametrize("name", CITIES)
def test_each_city_is_one_hour_of_routable_flows_and_one_program_a_signal(name: str) -> None:
    folder = CONFIGS / "nets" / name
    assert sorted(p.name for p in folder.iterdir()) == sorted(f"{name}.{ext}" for ext in ("net.xml", "rou.xml", "sumocfg"))
    scenario = load_scenario(load_config(CONFIGS / f"{name}_baselines.toml").scenario)  # refuses unroutable trips
    begin = BEGIN.get(name, 25200)
    assert (scenario.begin, scenario.end) == (begin, begin + 3600) and len(scenario.tls_ids) == SIGNALS[name]
    programs: dict[str, int] = {}
    for t in ET.parse(folder / f"{name}.net.xml").getroot().iter("tlLogic"):
        programs[t.get("id")] = programs.get(t.get("id"), 0) + 1
    assert set(programs.values()) == {1}, "several programs: the agents would read the first, SUMO run the last"
    flows = list(ET.parse(folder / f"{name}.rou.xml").getroot().iter("flow"))
    assert flows and all(re.fullmatch(r"exp\([0-9.e-]+\)", f.get("period")) for f in flows), "Poisson: new arrivals per seed"
    begins = sorted({float(f.get("begin")) for f in flows})
    assert begins == [begin + 720 * i for i in range(5)], "5 intervals of 12 minutes from the hour's start"
    per_interval = [sum(float(f.get("period")[4:-1]) for f in flows if float(f.get("begin")) == b) for b in begins]
    if name in MEASURED:  # the counts measured in each interval, not a profile
        assert 0.5 < sum(per_interval) * 720 / 2325 <= 1.0, "the measured hour's vehicles, nearly all routable"
    else:
        assert np.allclose(np.array(per_interval) / per_interval[0], [1, 1.5, 2, 1.5, 1], rtol=1e-4), "the peak profile"
    cfg_text = (folder / f"{name}.sumocfg").read_text()
    assert re.search(r"with SUMO \d+\.\d+", cfg_text), "the sumocfg says which SUMO built it"
    marked = [p.name for p in CONFIGS.glob(f"*{name}*.toml") if "HELD OUT" in p.read_text()]
    assert len(marked) == (3 if name in HELD_OUT else 0), marked


@pytest.mark.parametrize("name", ["a10kw", "fokr_bs"])  # the smallest of each kind of demand
def test_the_build_is_deterministic_and_matches_the_committed_files(tmp_path: Path, build_script, name: str) -> None:
    """A small city built twice gives the same bytes; with the SUMO version the committed files
    were built with, the same bytes as those."""
    first, second = tmp_path / "a", tmp_path / "b"
    build_script.build(name, first)
    build_script.build(name, second)
    files = sorted(p.name for p in (first / name).iterdir())
    assert files == [f"{name}.net.xml", f"{name}.rou.xml", f"{name}.sumocfg"]
    for f in files:
        assert (first / name / f).read_bytes() == (second / name / f).read_bytes(), f"{f} differs between two builds"
    committed = CONFIGS / "nets" / name
    version = re.search(r"with SUMO (\S+)", (committed / f"{name}.sumocfg").read_text()).group(1)
    if version != build_script.sumo_version():
        pytest.skip(f"the committed files were built with SUMO {version}, this is {build_script.sumo_version()}")
    for f in files:
        assert (first / name / f).read_bytes() == (committed / f).read_bytes(), \
            f"configs/nets/{name}/{f} is not what launch/build_cities.py writes: rerun it"


@pytest.mark.slow
def test_a_tiny_real_city_piece_warm_starts_trains_and_evaluates_with_two_workers(tmp_path: Path) -> None:
    """fkk_in (2 real signals) for its first ~5 simulated minutes: the warm start records max-pressure
    in the actors' processes and clones it, two actors train from it, and the checkpoint evaluates."""
    import json
    import subprocess
    import sys
    run = tmp_path / "run"
    common = ["--set", "scenario.end=25500", "--set", 'env.observation="traffic"']
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "train", "--config", str(CONFIGS / "a3c_fkk_in.toml"),
                           "--workers", "2", "--max-steps", "150", "--run-dir", str(run), *common,
                           "--set", 'warm_start.teacher="max-pressure"', "--set", "warm_start.updates=100",
                           "--set", "warm_start.episodes=1", "--set", "warm_start.keep_weight=1.0",
                           "--set", "env.pending_weight=5", "--set", "train.eval_every_episodes=2",
                           "--set", "train.eval_episodes=1"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    warm = [e for e in events if e["event"] == "warm_start"]
    assert len(warm) == 1 and warm[0]["teacher"] == "max-pressure" and warm[0]["samples"] > 0
    done = [e for e in events if e["event"] == "done"]
    assert done and done[0]["episodes"] >= 1 and done[0]["updates"] > 0
    out = tmp_path / "rows.json"
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--controller", f"checkpoint:{run}",
                           "--episodes", "1", "--json", str(out), *common], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    row = json.loads(out.read_text())[0]
    assert row["vehicles_finished"] > 0 and not row["sim_error"]
