"""The shipped four-phase junction: it is what its build script writes, and it trains like a user's files."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from helpers import load_launch_script

from dist_tlc.config import load_config
from dist_tlc.env.phases import green_phases
from dist_tlc.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
NET_DIR = ROOT / "configs" / "nets" / "four_phase"
CONFIG = ROOT / "configs" / "a3c_four_phase.toml"


def _net_summary(path: Path) -> tuple:
    """What the trainer depends on, not netconvert's formatting (which may change across SUMO versions)."""
    root = ET.parse(path).getroot()
    phases = tuple((p.get("state"), p.get("duration")) for p in root.find("tlLogic").iter("phase"))
    conns = sorted((c.get("from"), c.get("to"), c.get("fromLane"), c.get("toLane"), c.get("linkIndex"))
                   for c in root.iter("connection") if c.get("tl"))
    lanes = sorted((l.get("id"), l.get("length")) for l in root.iter("lane") if not l.get("id").startswith(":"))
    return phases, conns, lanes


@pytest.mark.parametrize("demand, shipped", [("main-side", NET_DIR), ("heavy-left", NET_DIR.parent / "four_phase_heavy_left")])
def test_shipped_files_are_what_the_build_script_writes(tmp_path, demand, shipped):
    load_launch_script("build_four_phase").build(tmp_path, demand)
    assert _net_summary(shipped / "four_phase.net.xml") == _net_summary(tmp_path / "four_phase.net.xml"), \
        "rerun launch/build_four_phase.py"
    for name in ("four_phase.rou.xml", "four_phase.sumocfg", "four_phase.con.xml"):
        assert (shipped / name).read_text() == (tmp_path / name).read_text(), \
            f"{shipped / name}: rerun launch/build_four_phase.py --demand {demand}"


def test_heavy_left_demand_doubles_the_main_road_lefts():
    demands = load_launch_script("build_four_phase").DEMANDS
    assert demands["heavy-left"]["E"][2] == 2 * demands["main-side"]["E"][2]
    assert demands["heavy-left"]["N"] == demands["main-side"]["N"], "the side road is the same"


def test_four_greens_with_protected_lefts_and_asymmetric_flows():
    scenario = load_scenario(load_config(CONFIG).scenario)
    states = [p.get("state") for p in ET.parse(scenario.net_file).getroot().find("tlLogic").iter("phase")]
    greens = green_phases(states)
    assert len(greens) == 4, greens
    protected_left_only = [g for g in greens if g.count("G") == 2 and "g" not in g]
    assert len(protected_left_only) == 2, "one protected-left phase per road"
    rates = {f.get("id"): float(f.get("probability")) for f in ET.parse(scenario.route_files[0]).getroot().iter("flow")}
    assert len(rates) == 12  # 4 arms x (through, right, left)
    main = sum(p for k, p in rates.items() if k[0] in "EW")
    side = sum(p for k, p in rates.items() if k[0] in "NS")
    assert main > 1.5 * side, "the main road carries more than the side road"


@pytest.mark.sumo
def test_episode_seeds_draw_different_arrivals_from_the_same_flows():
    from dist_tlc.env import make_signal_env

    cfg = load_config(CONFIG, overrides={"scenario.episode_seconds": 200, "env.observation": "vector"})
    inserted = []
    with make_signal_env(cfg) as env:
        assert env.n_actions == 4
        for seed in (0, 0, 1):
            _, info = env.reset(seed=seed)
            while "episode_metrics" not in info:
                _, _, _, _, info = env.step(int(info["green"]))
            inserted.append((info["episode_metrics"]["vehicles_finished"], info["episode_metrics"]["mean_waiting_time"]))
    assert inserted[0] == inserted[1], "one seed, one episode"
    assert inserted[0] != inserted[2], "another seed, other arrivals"


@pytest.mark.sumo
def test_camera_episode_on_the_four_phase_junction_shows_vehicles():
    from dist_tlc.camera import VEHICLE
    from dist_tlc.env import make_signal_env

    cfg = load_config(CONFIG, overrides={"scenario.episode_seconds": 120})
    rng = np.random.default_rng(0)
    with make_signal_env(cfg) as env:
        obs, info = env.reset(seed=3)
        while "episode_metrics" not in info:
            obs, _, _, _, info = env.step(int(rng.integers(env.n_actions)))
    assert obs.shape == (cfg.env.frame_stack, cfg.env.frame_size, cfg.env.frame_size)
    assert len(env.incoming) == 8, env.incoming
    assert (obs[-1] == VEHICLE).sum() > 0, "vehicles queue on the approaches after two minutes"


@pytest.mark.slow
@pytest.mark.sumo
def test_launcher_trains_and_evaluates_on_the_four_phase_files(tmp_path):
    """The multiprocess launcher on a user's files: actors and evaluator load the network from the
    run's own config.toml, whose relative sumocfg was resolved against the config file."""
    import json
    import subprocess
    import sys

    from dist_tlc.rundir import load_checkpoint

    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(CONFIG),
                           "--workers", "2", "--max-steps", "240", "--run-dir", str(run),
                           "--set", "scenario.episode_seconds=100", "--set", "a3c.rollout_steps=8",
                           "--set", "train.eval_every_episodes=2", "--set", "train.eval_episodes=1"],
                          capture_output=True, text=True, timeout=240, cwd=tmp_path)  # not the repo: paths must resolve
    assert proc.returncode == 0, proc.stderr[-3000:]
    resolved = load_config(run / "config.toml")
    assert Path(resolved.scenario.sumocfg).is_absolute() and Path(resolved.scenario.sumocfg).is_file()
    ckpt = sorted((run / "checkpoints").glob("ckpt_*.pt"))[-1]
    state = load_checkpoint(ckpt)
    assert state["counters"]["updates"] > 0
    assert (run / "eval.csv").read_text().count("\n") >= 2, "at least one evaluation episode"
    out = tmp_path / "rows.json"
    ev = subprocess.run([sys.executable, str(ROOT / "launch" / "evaluate.py"), "--config",
                         str(ROOT / "configs" / "four_phase_baselines.toml"), "--set", "scenario.episode_seconds=100",
                         "--controller", f"checkpoint:{run},network-program", "--episodes", "1", "--json", str(out)],
                        capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert ev.returncode == 0, ev.stderr[-2000:]
    rows = json.loads(out.read_text())
    assert len(rows) == 2 and all(r["decisions"] == 20 for r in rows)
