"""The outputs a user expects (issue 24, item 2): per-signal figures as CSV with the level of service,
SUMO's tripinfo per episode, a per-decision CSV, extra SUMO options (scenario.sumo_args); signals in
natural order. The files of one real `dist-tlc evaluate` are checked against each other and against
its --json rows, so a column that says something else than the episode did fails."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

import pytest

from dist_tlc.config import ConfigError, load_config
from dist_tlc.episodes import format_signal_table, level_of_service, natural_key, signal_rows
from dist_tlc.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parent.parent
GRID2 = ROOT / "configs" / "grid2x2_baselines.toml"
SMOKE = ROOT / "configs" / "smoke.toml"


def evaluate_cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def read_csv(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def grid_outputs(tmp_path_factory):
    """Two controllers x 2 episodes of 150 s on the 2x2 grid with every output on, and the same
    evaluation without them (for the tripinfo device's effect)."""
    out = tmp_path_factory.mktemp("outputs")
    common = ["--config", str(GRID2), "--controller", "actuated,max-pressure", "--episodes", "2",
              "--seed", "7", "--set", "scenario.episode_seconds=150"]
    with_files = evaluate_cli(*common, "--json", str(out / "rows.json"), "--csv", str(out / "signals.csv"),
                              "--decisions-csv", str(out / "decisions.csv"), "--tripinfo", str(out / "trips"))
    assert with_files.returncode == 0, with_files.stderr[-3000:]
    plain = evaluate_cli(*common, "--json", str(out / "plain.json"))
    assert plain.returncode == 0, plain.stderr[-3000:]
    return out, with_files


@pytest.mark.slow
@pytest.mark.sumo
def test_tripinfo_is_one_complete_file_per_episode_with_every_vehicle(grid_outputs):
    out, _ = grid_outputs
    rows = json.loads((out / "rows.json").read_text())
    assert len(rows) == 4
    for row in rows:
        path = out / "trips" / row["controller"] / f"seed{row['seed']}.xml"
        trips = ET.parse(path).getroot().findall("tripinfo")  # parses: the file was finished
        arrived = [t for t in trips if float(t.get("arrival")) >= 0]
        assert len(arrived) == row["vehicles_finished"], path
        assert len(trips) == row["vehicles_finished"] + row["vehicles_unfinished"], path
        # SUMO's own means agree with the row's: the file is this episode's, not another's
        assert sum(float(t.get("timeLoss")) for t in trips) / len(trips) == pytest.approx(row["mean_time_loss"],
                                                                                           rel=1e-3)
        assert sum(float(t.get("duration")) for t in arrived) / len(arrived) == pytest.approx(
            row["mean_trip_duration"], rel=1e-3)


@pytest.mark.slow
@pytest.mark.sumo
def test_a_tripinfo_device_does_not_change_the_episodes(grid_outputs):
    out, _ = grid_outputs
    drop = ("signals",)
    with_files = [{k: v for k, v in r.items() if k not in drop} for r in json.loads((out / "rows.json").read_text())]
    plain = [{k: v for k, v in r.items() if k not in drop} for r in json.loads((out / "plain.json").read_text())]
    assert with_files == plain


@pytest.mark.slow
@pytest.mark.sumo
def test_the_decisions_csv_is_every_decision_of_every_signal_as_the_env_reported_it(grid_outputs):
    out, _ = grid_outputs
    rows = json.loads((out / "rows.json").read_text())
    decisions = read_csv(out / "decisions.csv")
    cfg = load_config(GRID2)
    by_episode = defaultdict(list)
    for d in decisions:
        by_episode[(d["controller"], int(d["seed"]))].append(d)
    assert set(by_episode) == {(r["controller"], r["seed"]) for r in rows}
    for row in rows:
        ds = by_episode[(row["controller"], row["seed"])]
        assert len(ds) == row["decisions"] * 4  # one row per decision per signal
        assert [int(d["decision"]) for d in ds[::4]] == list(range(1, row["decisions"] + 1))
        times = sorted({float(d["sim_time"]) for d in ds})
        assert all(b - a == cfg.env.delta_t for a, b in zip(times, times[1:]))
        for d in ds:  # the config's reward (wait_added x reward_scale), as the env computed it
            assert float(d["reward"]) == pytest.approx(-float(d["wait_added"]) * cfg.env.reward_scale, abs=1e-9)
        # per signal: the waiting seconds added over the episode / seconds = the row's mean queue, and
        # / the vehicles seen there = its delay per vehicle
        seconds = row["decisions"] * cfg.env.delta_t
        for s in row["signals"]:
            wait = sum(float(d["wait_added"]) for d in ds if d["signal"] == s["tls_id"])
            assert wait / seconds == pytest.approx(s["mean_queue"])
            assert s["vehicles"] > 0 and wait / s["vehicles"] == pytest.approx(s["delay_per_vehicle"])
        total = defaultdict(float)
        for d in ds:
            total[int(d["decision"])] += int(d["queue"])
        assert all(int(d["network_queue"]) == total[int(d["decision"])] for d in ds)
    switched = sum(int(d["switched"]) for d in decisions if d["controller"] == "max-pressure")
    assert switched == sum(r["switches"] for r in rows if r["controller"] == "max-pressure")


@pytest.mark.slow
@pytest.mark.sumo
def test_the_signal_csv_is_the_mean_over_episodes_with_its_level_of_service(grid_outputs):
    out, proc = grid_outputs
    rows = json.loads((out / "rows.json").read_text())
    table = read_csv(out / "signals.csv")
    assert [(r["controller"], r["signal"]) for r in table] == [
        (c, s) for c in ("actuated", "max-pressure") for s in ("A0", "A1", "B0", "B1")]
    for r in table:
        eps = [s for row in rows if row["controller"] == r["controller"] for s in row["signals"]
               if s["tls_id"] == r["signal"]]
        assert int(r["episodes"]) == len(eps) == 2
        for key in ("mean_queue", "delay_per_vehicle", "vehicles", "switches"):
            assert float(r[key]) == pytest.approx(sum(e[key] for e in eps) / 2, abs=1e-4)
        assert r["los"] == level_of_service(float(r["delay_per_vehicle"]))
    # the table on stdout carries the same figures
    a0 = next(r for r in table if r["controller"] == "actuated" and r["signal"] == "A0")
    line = next(line for line in proc.stdout.splitlines() if line.startswith("| A0 "))
    assert f"{float(a0['mean_queue']):.2f}, {float(a0['delay_per_vehicle']):.1f} s {a0['los']}" in line


def test_level_of_service_uses_the_hcm_thresholds():
    cases = {0.0: "A", 10.0: "A", 10.01: "B", 20.0: "B", 34.9: "C", 35.0: "C", 55.0: "D", 55.1: "E", 80.0: "E",
             80.01: "F", 300.0: "F"}
    assert {d: level_of_service(d) for d in cases} == cases


def test_signals_are_listed_in_natural_order():
    assert sorted(["10", "2", "1", "J10", "J9", "B1", "A10", "A2"], key=natural_key) == [
        "1", "2", "10", "A2", "A10", "B1", "J9", "J10"]
    rows = [{"controller": "c", "seed": 0, "sim_error": "",
             "signals": [{"tls_id": t, "mean_queue": q, "delay_per_vehicle": 12.0 * q, "green_share": [0.5, 0.5]}
                         for t, q in (("10", 1.0), ("2", 2.0), ("1", 3.0))]}]
    assert [r["signal"] for r in signal_rows({"c": rows})] == ["1", "2", "10"]
    text = format_signal_table({"c": rows})
    assert [line.split("|")[1].strip() for line in text.splitlines()[2:]] == ["1", "2", "10"]
    assert "2.00, 24.0 s C (50/50%)" in text  # queue 2, delay 24 s: LOS C


# ------------------------------------------------------------------------------ scenario.sumo_args
@pytest.mark.sumo  # SUMO's option table (sumo --save-template)
def test_sumo_args_refuse_what_dist_tlc_sets_outputs_and_unknown_options():
    cases = {("--seed", "3"): "dist_tlc sets --seed itself",
             ("--step-length", "0.5"): "dist_tlc sets --step-length itself",
             ("--tripinfo-output", "t.xml"): r"--tripinfo-output is an output.*--tripinfo DIR",
             ("--end", "50"): "set scenario.end",
             ("--time-to-teleport", "-1"): "set env.time_to_teleport",
             ("--no-such-option", "1"): "not an option of SUMO",
             ("--scale",): "--scale needs a value",
             ("--scale", "2", "3"): "'3' is not an option",
             ("--scale", "2", "--scale", "3"): "given twice"}
    for args, message in cases.items():
        cfg = load_config(SMOKE, {"scenario.sumo_args": list(args)})
        with pytest.raises(ScenarioError, match=message):
            load_scenario(cfg.scenario)
    with pytest.raises(ConfigError, match="scenario.sumo_args must be a list of strings"):
        load_config(SMOKE, {"scenario.sumo_args": [1, 2]})
    with pytest.raises(ConfigError, match="starting with an option"):
        load_config(SMOKE, {"scenario.sumo_args": ["2"]})


@pytest.mark.sumo  # SUMO's option table (sumo --save-template)
def test_sumo_args_read_as_sumo_reads_them_and_win_over_the_sumocfg(tmp_path):
    net = ROOT / "configs" / "nets" / "grid2x2"
    (tmp_path / "g.sumocfg").write_text(
        f'<configuration><input><net-file value="{net / "grid2x2.net.xml"}"/>'
        f'<route-files value="{net / "grid2x2.rou.xml"}"/></input>'
        '<processing><scale value="0.5"/><collision.action value="teleport"/></processing></configuration>')
    (tmp_path / "vtypes.add.xml").write_text('<additional><vType id="slowpoke" maxSpeed="5"/></additional>')
    (tmp_path / "my.toml").write_text(
        '[scenario]\nkind = "files"\nsumocfg = "g.sumocfg"\ntls_ids = "all"\n'
        'sumo_args = ["--scale=2", "--collision.check-junctions", "--additional-files", "vtypes.add.xml"]\n')
    cfg = load_config(tmp_path / "my.toml")
    # '--scale=2' read as SUMO reads it, a bare boolean is true, a file relative to the config
    assert cfg.scenario.sumo_args == ["--scale", "2", "--collision.check-junctions", "true",
                                      "--additional-files", str(tmp_path / "vtypes.add.xml")]
    extra = load_scenario(cfg.scenario).extra_args
    assert extra.count("--scale") == 1 and extra[extra.index("--scale") + 1] == "2"  # ours, not the file's 0.5
    assert extra[extra.index("--collision.action") + 1] == "teleport"  # the file's other options still pass
    assert extra[extra.index("--additional-files") + 1] == str(tmp_path / "vtypes.add.xml")
    missing = load_config(tmp_path / "my.toml", {"scenario.sumo_args": ["--additional-files", "none.add.xml"]})
    with pytest.raises(ScenarioError, match="none.add.xml"):
        load_scenario(missing.scenario)


@pytest.mark.sumo
def test_sumo_args_reach_sumo(tmp_path):
    """--scale 2 doubles the paper scenario's insertions in the same seed's episode (every vehicle
    twice); an option SUMO refuses at load time would fail the episode instead."""
    def departures(args: list[str]) -> int:
        from dist_tlc.env import make_network_env
        cfg = load_config(SMOKE, {"scenario.sumo_args": args, "env.observation": "vector",
                                  "scenario.episode_seconds": 100})
        with make_network_env(cfg, program="network") as env:
            _, info = env.reset(seed=3)
            while "episode_metrics" not in info:
                _, _, _, _, info = env.step(None)
        m = info["episode_metrics"]
        return m["vehicles_finished"] + m["vehicles_unfinished"] + m["vehicles_pending"]
    once, twice = departures([]), departures(["--scale", "2"])
    assert once > 10 and twice == 2 * once


# ------------------------------------------------------------------------------ the report
def test_the_report_writes_signals_csv_and_a_per_signal_table_with_los(tmp_path):
    """A hand-made network run (2 epochs x 2 episodes) and given actuated rows: signals.csv holds the
    mean over the last epochs' episodes per signal, and network.md its table, delay and LOS included."""
    from dist_tlc.tools.report import make_report

    run = tmp_path / "run"
    run.mkdir()
    cfg = load_config(GRID2, {"train.eval_episodes": 2, "train.eval_seed": 500, "env.observation": "camera"})
    (run / "config.toml").write_text(cfg.to_toml())
    ids = ("A0", "A1", "B0", "B1")

    def signals(delay: float) -> list[dict]:
        return [{"tls_id": t, "mean_queue": delay / 10 + i, "delay_per_vehicle": delay + 10 * i, "vehicles": 20,
                 "switches": 4, "green_share": [0.25, 0.75]} for i, t in enumerate(ids)]
    with open(run / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["time_s", "epoch", "seed", "mean_queue", "mean_waiting_time",
                                          "mean_reward", "mean_delay", "signals"])
        w.writeheader()
        for epoch, delay in ((1, 50.0), (2, 20.0)):
            for j, seed in enumerate((500, 501)):
                d = delay + 2 * j
                w.writerow({"time_s": 60 * epoch, "epoch": epoch, "seed": seed, "mean_queue": d / 10,
                            "mean_waiting_time": d / 2, "mean_reward": -d / 100, "mean_delay": d,
                            "signals": json.dumps(signals(d))})
    base = [{"controller": "actuated", "seed": s, "mean_queue": 3.0, "mean_waiting_time": 15.0, "mean_reward": -0.3,
             "mean_delay": 40.0, "signals": signals(60.0)} for s in (500, 501)]
    (tmp_path / "base.json").write_text(json.dumps(base))

    def no_sumo(*_):
        raise AssertionError("the given baseline rows should have been used")
    result = make_report([run], tmp_path / "out", last_k=1, baselines=["actuated"],
                         baseline_json=tmp_path / "base.json", evaluate_fn=no_sumo)
    assert "signals.csv" in result["files"]
    table = read_csv(tmp_path / "out" / "signals.csv")
    agent = [r for r in table if r["controller"] != "actuated"]
    # the agent over its last epoch (episodes of 20 and 22 s on A0): mean 21 s, LOS C; B1: +30 s -> 51 s, D
    assert [r["signal"] for r in agent] == list(ids)
    assert [float(r["delay_per_vehicle"]) for r in agent] == [21.0, 31.0, 41.0, 51.0]
    assert [r["los"] for r in agent] == ["C", "C", "D", "D"]
    assert [r["los"] for r in table if r["controller"] == "actuated"] == ["E", "E", "E", "F"]  # 60, 70, 80, 90 s
    text = (tmp_path / "out" / "network.md").read_text()
    assert "### Per signal" in text and "21.0 s C" in text and "[signals.csv](signals.csv)" in text
