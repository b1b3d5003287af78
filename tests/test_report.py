"""launch/report.py and dist_tlc.report on hand-made run directories (no SUMO, except the last test)."""
from __future__ import annotations

import csv
import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from dist_tlc.config import Config
from dist_tlc.tools.report import ReportError, baseline_key, crossings, epoch_times, load_run, make_report

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (1_000_000, 1_000_001)  # Config().train.eval_seed and the next: eval_episodes = 2
EVAL_COLS = ["mean_queue", "mean_waiting_time", "mean_time_loss", "vehicles_finished", "vehicles_unfinished",
             "mean_reward", "teleports", "switches", "decisions", "seed", "epoch", "param_version", "train_steps",
             "train_episodes"]

# epoch -> two evaluation episodes of (queue, waiting time, reward); (time_s, train_steps) of the epoch
CAMERA = {1: [(10.0, 100.0, -1.0), (8.0, 80.0, -0.8)],
          2: [(4.0, 30.0, -0.4), (2.0, 20.0, -0.2)],
          3: [(2.5, 50.0, -0.3), (1.5, 40.0, -0.1)],
          4: [(1.2, 12.0, -0.1), (0.8, 8.0, -0.06)],
          5: [(0.7, 6.0, -0.05), (0.5, 4.0, -0.03)]}
CAMERA_AT = {1: (60.0, 1000), 2: (120.0, 2000), 3: (180.0, 3000), 4: (240.0, 4000), 5: (300.0, 5000)}
# the same epochs' means, worked out by hand: (queue, waiting, reward)
CAMERA_MEANS = {3: (2.0, 45.0, -0.2), 4: (1.0, 10.0, -0.08), 5: (0.6, 5.0, -0.04)}

SNN = {1: [(7.0, 70.0, -0.7), (5.0, 50.0, -0.5)],
       2: [(5.5, 55.0, -0.6), (4.5, 45.0, -0.4)],
       3: [(4.0, 38.0, -0.5), (4.0, 42.0, -0.3)]}
SNN_MEANS = {1: (6.0, 60.0, -0.6), 2: (5.0, 50.0, -0.5), 3: (4.0, 40.0, -0.4)}
# SNN's eval.csv has no time_s: times come from the run's eval events
SNN_EVENTS = [{"event": "start", "run_id": "1234", "algo": "a3c", "mode": "distributed", "workers": 2},
              {"event": "eval", "epoch": 1, "param_version": 3, "mean_waiting_time": 60.0, "time_s": 60.0},
              {"event": "checkpoint", "updates": 3, "steps": 100, "time_s": 65.0},
              {"event": "eval", "epoch": 2, "param_version": 9, "mean_waiting_time": 50.0, "time_s": 150.0},
              {"event": "eval", "epoch": 3, "param_version": 15, "mean_waiting_time": 40.0, "time_s": 240.0}]

# baseline episodes on SEEDS: (queue, waiting, reward); means by hand in BASE_MEANS
BASE = {"fixed-time": [(4.0, 38.0, -0.45), (6.0, 42.0, -0.55)],
        "actuated": [(2.0, 20.0, -0.2), (3.0, 24.0, -0.3)],
        "max-pressure": [(1.0, 7.0, -0.1), (1.4, 9.0, -0.1)],
        "random": [(0.3, 2.0, -0.02), (0.5, 4.0, -0.04)]}
BASE_MEANS = {"fixed-time": (5.0, 40.0, -0.5), "actuated": (2.5, 22.0, -0.25), "max-pressure": (1.2, 8.0, -0.1),
              "random": (0.4, 3.0, -0.03)}


def make_run(path: Path, epochs: dict, at: dict | None, observation: str = "camera", algo: str = "a3c",
             events: list[dict] | None = None, eval_seed: int = SEEDS[0]) -> Path:
    path.mkdir(parents=True)
    cfg = Config()
    cfg.train.eval_episodes, cfg.train.algo, cfg.train.eval_seed = 2, algo, eval_seed
    cfg.env.observation = observation
    (path / "config.toml").write_text(cfg.to_toml())
    cols = (["time_s"] if at else []) + EVAL_COLS
    with open(path / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for epoch, episodes in epochs.items():
            t, steps = at[epoch] if at else (None, 100 * epoch)
            for j, (q, wait, r) in enumerate(episodes):
                row = dict(mean_queue=q, mean_waiting_time=wait, mean_time_loss=wait + 5, vehicles_finished=200,
                           vehicles_unfinished=10, mean_reward=r, teleports=0, switches=30, decisions=200,
                           seed=eval_seed + j, epoch=epoch, param_version=3 * epoch, train_steps=steps,
                           train_episodes=10 * epoch)
                if at:
                    row["time_s"] = t
                w.writerow(row)
    with open(path / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "train/steps", "train/episodes", "eval/epoch", "eval/mean_waiting_time"])
        last = max(epochs)
        w.writerow([15.0, 250, 3, "", ""])
        w.writerow([(at[last][0] if at else 200.0) + 10.0, 5500 if at else 400, 10 * last, last, 1.0])
    if events:
        (path / "events.jsonl").write_text("".join(json.dumps({"wall": 0.0, **e}) + "\n" for e in events))
    return path


def baseline_rows(seeds=SEEDS) -> list[dict]:
    return [{"controller": name, "seed": seed, "mean_queue": q, "mean_waiting_time": w, "mean_reward": r,
             "teleports": 0} for name, eps in BASE.items() for seed, (q, w, r) in zip(seeds, eps)]


@pytest.fixture()
def runs(tmp_path):
    camera = make_run(tmp_path / "a3c-camera", CAMERA, CAMERA_AT)
    snn = make_run(tmp_path / "a3c-vector", SNN, None, observation="vector", events=SNN_EVENTS)
    given = tmp_path / "baselines_given.json"
    given.write_text(json.dumps(baseline_rows()))
    return camera, snn, given


def no_sumo(*_):
    raise AssertionError("the given baseline rows should have been used, not evaluated")


def stats(values):
    mean = sum(values) / len(values)
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1))


def read_table1(out: Path) -> dict[str, dict]:
    with open(out / "table1.csv", newline="") as f:
        return {r["method"]: r for r in csv.DictReader(f)}


def test_table1_is_mean_and_std_over_the_last_k_epochs_with_the_papers_reductions(runs, tmp_path):
    camera, snn, given = runs
    out = tmp_path / "out"
    make_report([camera, snn], out, last_k=3, baseline_json=given, evaluate_fn=no_sumo)
    t = read_table1(out)
    assert list(t) == ["A3C camera", "A3C SNN", "fixed-time", "actuated", "max-pressure", "random"]
    cam = t["A3C camera"]
    assert (cam["n"], cam["n_of"], cam["epochs"]) == ("3", "epochs", "3-5"), "epochs 1 and 2 are not in the last 3"
    for i, metric in enumerate(("queue", "delay", "reward")):
        mean, std = stats([CAMERA_MEANS[e][i] for e in (3, 4, 5)])
        assert float(cam[f"{metric}_mean"]) == pytest.approx(mean, rel=1e-5), metric
        assert float(cam[f"{metric}_std"]) == pytest.approx(std, rel=1e-5), metric
    assert float(t["A3C SNN"]["delay_mean"]) == pytest.approx(50.0) and t["A3C SNN"]["n"] == "3"
    ft = t["fixed-time"]
    assert (ft["n"], ft["n_of"]) == ("2", "episodes")
    assert float(ft["delay_mean"]) == pytest.approx(40.0) and float(ft["delay_std"]) == pytest.approx(math.sqrt(8))
    # camera over epochs 3-5: queue 1.2, delay 20; SNN: queue 5, delay 50; fixed-time: queue 5, delay 40
    assert float(cam["delay_vs_fixed-time_pct"]) == pytest.approx((40 - 20) / 40 * 100, rel=1e-5)
    assert float(cam["queue_vs_fixed-time_pct"]) == pytest.approx((5 - 1.2) / 5 * 100, rel=1e-5)
    assert float(cam["delay_vs_SNN_pct"]) == pytest.approx((50 - 20) / 50 * 100, rel=1e-5)
    assert float(cam["queue_vs_SNN_pct"]) == pytest.approx((5 - 1.2) / 5 * 100, rel=1e-5)
    assert t["A3C SNN"]["delay_vs_SNN_pct"] == "" and ft["delay_vs_fixed-time_pct"] == ""
    assert float(t["max-pressure"]["delay_vs_fixed-time_pct"]) == pytest.approx((40 - 8) / 40 * 100)
    md = (out / "table1.md").read_text()
    assert "| Queue (vehicles) | (1.20, 0.721) | (5.00, 1.00) | (5.00, 1.41) |" in md
    assert "mean waiting time per vehicle" in md and "A3C camera (n = 3)" in md and "fixed-time (n = 2)" in md


def test_last_k_larger_than_the_run_uses_every_epoch(runs, tmp_path):
    camera, _, given = runs
    make_report([camera], tmp_path / "out", last_k=10, baseline_json=given, evaluate_fn=no_sumo)
    cam = read_table1(tmp_path / "out")["A3C camera"]
    assert cam["n"] == "5" and float(cam["delay_mean"]) == pytest.approx((90 + 25 + 45 + 10 + 5) / 5)


def test_until_minutes_compares_runs_at_one_wall_clock_budget(runs, tmp_path):
    camera, snn, given = runs
    out = tmp_path / "out"
    make_report([camera], out, last_k=2, baseline_json=given, evaluate_fn=no_sumo, until_minutes=3.5)
    cam = read_table1(out)["A3C camera"]
    assert cam["epochs"] == "2-3", "epochs 4 and 5 came after 3.5 minutes (240 s, 300 s)"
    mean, std = stats([25.0, 45.0])  # epoch means of waiting time, epochs 2 and 3
    assert float(cam["delay_mean"]) == pytest.approx(mean) and float(cam["delay_std"]) == pytest.approx(std)
    learning = (out / "learning.md").read_text()
    assert "cut at 3.5 min" in learning and "3.50 min wall-clock, 3000 train steps" in learning
    with pytest.raises(ReportError, match="no epoch was evaluated within the first 0.5 minutes"):
        make_report([camera], out, baseline_json=given, evaluate_fn=no_sumo, until_minutes=0.5)
    with pytest.raises(ReportError, match="must be > 0"):
        make_report([camera], out, baseline_json=given, evaluate_fn=no_sumo, until_minutes=0)


def test_gridlock_signs_in_runs_and_baselines_are_named(runs, tmp_path):
    camera, _, _ = runs
    text = (camera / "eval.csv").read_text().splitlines()
    cols = text[0].split(",")
    row = text[7].split(",")  # epoch 4, first episode
    row[cols.index("teleports")] = "3"
    (camera / "eval.csv").write_text("\n".join([*text[:7], ",".join(row), *text[8:]]) + "\n")
    rows = baseline_rows()
    rows[2]["vehicles_pending"] = 55  # actuated, seed 1000000
    rows[3]["vehicles_pending"] = 1  # one vehicle due in the last second is not a spill-back
    given = tmp_path / "given.json"
    given.write_text(json.dumps(rows))
    out = tmp_path / "out"
    make_report([camera], out, baseline_json=given, evaluate_fn=no_sumo)
    learning = (out / "learning.md").read_text()
    assert "gridlock signs in 1 of 10 evaluation episodes of the whole run" in learning and "epochs 4" in learning
    assert "baseline actuated: gridlock signs in 1 of 2 episodes" in learning and "seeds 1000000" in learning
    assert "baseline fixed-time: gridlock" not in learning


def test_learning_md_gives_time_and_steps_to_first_beat_each_baseline(runs, tmp_path):
    camera, snn, given = runs
    out = tmp_path / "out"
    res = make_report([camera, snn], out, last_k=3, baseline_json=given, evaluate_fn=no_sumo)
    # camera epoch means: 90, 25, 45, 10, 5 s at 1, 2, 3, 4, 5 min
    cross = {c.baseline: c for c in crossings(res["runs"][0], res["baselines"], list(BASE))}
    assert cross["fixed-time"].level == pytest.approx(40.0)
    assert (cross["fixed-time"].first.epoch, cross["fixed-time"].stays.epoch) == (2, 4), "epoch 3 goes back above 40"
    assert (cross["actuated"].first.epoch, cross["max-pressure"].first.epoch) == (4, 5)
    assert cross["random"].first is None and cross["random"].stays is None
    text = (out / "learning.md").read_text()
    cam, snn_part = text.split("### A3C SNN")
    assert "| fixed-time | 40.00 | 2 | 2.00 | 2000 | 4 | 4.00 | 4000 |" in cam
    assert "| actuated | 22.00 | 4 | 4.00 | 4000 | 4 | 4.00 | 4000 |" in cam
    assert "| max-pressure | 8.00 | 5 | 5.00 | 5000 | 5 | 5.00 | 5000 |" in cam
    assert "| random | 3.00 | not reached | - | - | not at the end | - | - |" in cam
    assert "best epoch-mean waiting time: 5.00 s at epoch 5 (5.00 min, 5000 train steps)" in cam
    assert "total: 5.17 min wall-clock, 5500 train steps, 5 epochs evaluated" in cam
    # SNN reaches 40.0 at epoch 3: equal to fixed-time is not below it. Its times come from its eval events
    assert "| fixed-time | 40.00 | not reached |" in snn_part
    assert "| actuated | 22.00 | not reached |" in snn_part
    assert "best epoch-mean waiting time: 40.00 s at epoch 3 (4.00 min, 300 train steps)" in snn_part
    assert "events.jsonl" in snn_part


def test_epoch_times_fall_back_to_events_then_metrics(runs, tmp_path):
    _, snn, _ = runs
    rows = list(csv.DictReader(open(snn / "eval.csv")))
    assert epoch_times(snn, rows, [])[0] == {1: 60.0, 2: 150.0, 3: 240.0}
    (snn / "events.jsonl").unlink()
    with open(snn / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "train/steps", "eval/epoch"])
        w.writerows([[15, 10, ""], [30, 20, 1], [45, 30, 1], [60, 40, 3]])
    times, source = epoch_times(snn, rows, [])
    assert times == {1: 30.0, 2: 60.0, 3: 60.0} and "metrics.csv" in source, "epoch 2 is first seen done at 60 s"


@pytest.mark.slow
def test_baselines_are_cached_by_config_and_seeds(runs, tmp_path):
    camera, snn, _ = runs
    calls = []

    def fake_evaluate(cfg, spec, episodes, seed):
        calls.append((spec, episodes, seed, cfg.env.observation))
        eps = BASE[spec]
        return [{"controller": spec, "seed": seed + j, "mean_queue": q, "mean_waiting_time": w, "mean_reward": r}
                for j, (q, w, r) in enumerate(eps[:episodes])]

    out = tmp_path / "out"
    make_report([camera, snn], out, evaluate_fn=fake_evaluate)
    assert calls == [(s, 2, SEEDS[0], "vector") for s in BASE], "one evaluation per baseline, shared by both runs"
    cache = json.loads((out / "baselines.json").read_text())
    key = baseline_key(load_run(camera).cfg, list(SEEDS))
    assert cache["entries"][key]["seeds"] == list(SEEDS)
    assert cache["entries"][key]["rows"]["actuated"][1]["mean_waiting_time"] == 24.0
    make_report([camera], out, evaluate_fn=fake_evaluate)
    assert len(calls) == 4, "a rerun reads the cache"
    other = make_run(tmp_path / "other-seeds", CAMERA, CAMERA_AT, eval_seed=7)
    make_report([other], out, baselines=["fixed-time"], evaluate_fn=fake_evaluate)
    assert calls[4:] == [("fixed-time", 2, 7, "vector")], "other seeds are another cache entry"
    assert len(json.loads((out / "baselines.json").read_text())["entries"]) == 2
    make_report([camera, other], out, baselines=["fixed-time"], evaluate_fn=fake_evaluate)
    assert len(calls) == 5, "both entries come from the cache"
    assert list(read_table1(out)) == ["A3C camera (a3c-camera)", "A3C camera (other-seeds)",
                                      "fixed-time @ a3c-camera", "fixed-time @ other-seeds"]


def cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch" / "report.py"), *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR" and data[-8:-4] == b"IEND", f"{path.name} is truncated"
    return struct.unpack(">II", data[16:24])


@pytest.mark.slow
def test_cli_writes_tables_plots_and_report(runs, tmp_path):
    camera, snn, given = runs
    out = tmp_path / "report"
    proc = cli(camera, snn, "--out", out, "--last-k", "3", "--baseline-json", given)
    assert proc.returncode == 0, proc.stderr
    for name in ("reward.png", "delay.png", "queue.png", "delay_vs_time.png"):
        w, h = png_size(out / name)
        assert w > 300 and h > 200, name
    report = (out / "report.md").read_text()
    for name in ("reward.png", "delay.png", "queue.png", "delay_vs_time.png"):
        assert f"]({name})" in report, name
    assert "## Table 1" in report and "## Learning speed" in report
    assert f"launch/report.py {camera} {snn} --out {out} --last-k 3 --baseline-json {given}" in report
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    assert f"git commit `{commit.stdout.strip() or 'unknown'}" in report
    assert float(read_table1(out)["A3C camera"]["delay_mean"]) == pytest.approx(20.0)
    assert not (out / "baselines.json").exists(), "given rows are not written into the cache"


@pytest.mark.parametrize("keep, missing", [("config.toml", "eval.csv"), ("eval.csv", "config.toml")])
def test_cli_names_a_run_dir_that_is_not_one(runs, tmp_path, keep, missing):
    camera, _, given = runs
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / keep).write_text((camera / keep).read_text())
    proc = cli(camera, bad, "--out", tmp_path / "o", "--baseline-json", given)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and missing in lines[0], proc.stderr
    assert not (tmp_path / "o").exists()


def test_unknown_baseline_spec_is_an_error(runs, tmp_path):
    camera, _, _ = runs
    with pytest.raises(ReportError, match="unknown controller"):
        make_report([camera], tmp_path / "o", baselines=["fixed-time", "nope"], evaluate_fn=no_sumo)


@pytest.mark.sumo
def test_baselines_measure_the_same_with_vector_and_camera_observations():
    """Why baselines may be evaluated with vector observations: none of them looks at the frames."""
    from dist_tlc.config import load_config
    from dist_tlc.episodes import evaluate

    rows = {}
    for obs in ("camera", "vector"):
        cfg = load_config(ROOT / "configs" / "smoke.toml",
                          {"scenario.episode_seconds": 100, "env.observation": obs})
        rows[obs] = [r for spec in ("fixed-time", "actuated", "max-pressure", "random")
                     for r in evaluate(cfg, spec, 1, 1_000_000)]
    assert rows["camera"] == rows["vector"]
    assert len({r["mean_waiting_time"] for r in rows["vector"]}) > 1, "the controllers differ"


def test_table_numbers_show_float_noise_as_zero():
    from dist_tlc.tools.report import _v
    assert _v(4.46e-15) == "0" and _v(0.0) == "0"  # a converged greedy policy: identical epochs
    assert _v(0.0566) == "0.0566" and _v(-0.0589) == "-0.0589" and _v(2.8) == "2.80"


GRID2 = Path(__file__).resolve().parent.parent / "configs" / "grid2x2_baselines.toml"


def network_run(path: Path, seeds: list[int], epochs: tuple[int, int, int] = (1, 2, 3)) -> Path:
    """A run on the shipped 2x2 grid: 3 epochs x 2 evaluation episodes, each with per-signal queues."""
    from dist_tlc.config import load_config
    path.mkdir(parents=True)
    cfg = load_config(GRID2, {"train.eval_episodes": 2, "train.eval_seed": seeds[0], "train.algo": "a3c",
                              "env.observation": "camera", "env.max_red": 60})
    (path / "config.toml").write_text(cfg.to_toml())
    cols = ["time_s", "epoch", "seed", "mean_queue", "mean_waiting_time", "mean_reward", "mean_delay",
            "mean_trip_duration", "throughput_per_hour", "vehicles_pending", "teleports", "signals"]
    with open(path / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for epoch, delay in zip(epochs, (60.0, 40.0, 30.0)):
            for j, seed in enumerate(seeds):
                d = delay + 2.0 * j  # epoch means: 61, 41, 31
                w.writerow({"time_s": 60.0 * epoch, "epoch": epoch, "seed": seed, "mean_queue": d / 10,
                            "mean_waiting_time": d / 2, "mean_reward": -d / 100, "mean_delay": d,
                            "mean_trip_duration": 100 + d, "throughput_per_hour": 600.0, "vehicles_pending": 0,
                            "teleports": 0, "signals": json.dumps([{"tls_id": t, "mean_queue": d / 10 + i}
                                                                   for i, t in enumerate(("A0", "A1", "B0", "B1"))])})
    return path


def test_a_network_run_gets_network_table1_tail_curves_and_map(tmp_path):
    seeds = [2000, 2001]
    run = network_run(tmp_path / "grid", seeds)
    sig = lambda q: [{"tls_id": t, "mean_queue": q + i} for i, t in enumerate(("A0", "A1", "B0", "B1"))]  # noqa: E731
    base = [{"controller": "actuated", "seed": s, "mean_queue": 3.0, "mean_waiting_time": 15.0, "mean_reward": -0.3,
             "mean_delay": d, "mean_trip_duration": 130.0, "throughput_per_hour": 590.0, "vehicles_pending": p,
             "teleports": 0, "signals": sig(3.0)} for s, d, p in ((2000, 35.0, 0), (2001, 29.0, 4))]
    given = tmp_path / "base.json"
    given.write_text(json.dumps(base))
    out = tmp_path / "out"
    result = make_report([run], out, last_k=2, baselines=["actuated"], baseline_json=given, evaluate_fn=no_sumo)
    assert {"network.md", "network_delay.png", "network_delay_vs_time.png", "map.png"} <= set(result["files"])
    text = (out / "network.md").read_text()
    # agent, last 2 epochs: epoch means 41 and 31 -> 36 ± 7.07; actuated: 35 and 29 -> 32 ± 4.24
    assert "| network delay (s) | 36.00 ± 7.07 | 32.00 ± 4.24 |" in text
    assert "| episodes with gridlock signs | 0 / 4 | 1 / 2 |" in text
    # tail: the agent's 4 episodes (epochs 2-3) against actuated on the same seeds: 40 > 35, 42 > 29, 30 < 35, 32 > 29
    assert "| A3C camera | 4 | 36.00 | 42.0 | 3/4 | 0 |" in text
    assert (out / "map.png").stat().st_size > 10_000
    assert "## Network results" in (out / "report.md").read_text()


def report_against_actuated(runs, seeds, tmp_path):
    """make_report of `runs` into tmp_path/out against given actuated rows (35 s network delay per seed)."""
    base = [{"controller": "actuated", "seed": s, "mean_queue": 3.0, "mean_waiting_time": 15.0, "mean_reward": -0.3,
             "mean_delay": 35.0, "mean_trip_duration": 130.0, "throughput_per_hour": 590.0, "vehicles_pending": 0,
             "teleports": 0, "signals": []} for s in seeds]
    given = tmp_path / "base.json"
    given.write_text(json.dumps(base))
    make_report(runs, tmp_path / "out", last_k=2, baselines=["actuated"], baseline_json=given, evaluate_fn=no_sumo)


def test_the_tail_of_two_runs_compares_every_episode_of_each(tmp_path):
    """Two runs whose last epochs have different numbers (one skipped some): each run's episodes
    are all compared with the reference on their seeds, not only those of epochs the first run has."""
    seeds = [2000, 2001]
    a = network_run(tmp_path / "a", seeds)
    b = network_run(tmp_path / "b", seeds, epochs=(1, 3, 5))  # epochs 2 and 4 were never evaluated
    (b / "config.toml").write_text((b / "config.toml").read_text().replace('algo = "a3c"', 'algo = "apex"'))
    report_against_actuated([a, b], seeds, tmp_path)
    tail = [line for line in (tmp_path / "out" / "network.md").read_text().splitlines()
            if line.startswith(("| A3C camera | 4 |", "| Ape-X camera | 4 |"))]
    # each run's last 2 epochs: delays 40, 42, 30, 32 against 35: 2 of 4 worse, for both runs
    assert [line.split(" | ")[4] for line in tail] == ["2/4", "2/4"], tail


def test_baselines_run_by_their_own_rules_not_the_agents_safety_limits():
    from dist_tlc.config import load_config
    from dist_tlc.tools.report import baseline_cfg
    cfg = load_config(GRID2, {"env.max_red": 60, "env.max_green": 90, "env.observation": "camera"})
    b = baseline_cfg(cfg)
    assert (b.env.max_red, b.env.max_green, b.env.observation) == (0, 0, "vector")


def test_two_runs_of_one_algorithm_and_observation_stay_apart(tmp_path):
    """Two Ape-X camera runs (a rerun): each keeps its own column, tail row and epochs, named by its
    directory, and by the folder above it where the directories share a name."""
    seeds = [2000, 2001]
    a = network_run(tmp_path / "old" / "apex", seeds)
    b = network_run(tmp_path / "new" / "apex", seeds, epochs=(1, 3, 5))
    for run in (a, b):
        (run / "config.toml").write_text((run / "config.toml").read_text().replace('algo = "a3c"', 'algo = "apex"'))
    report_against_actuated([a, b], seeds, tmp_path)
    text = (tmp_path / "out" / "network.md").read_text()
    assert "| Ape-X camera (old/apex) | 4 |" in text and "| Ape-X camera (new/apex) | 4 |" in text, text
    assert set(read_table1(tmp_path / "out")) >= {"Ape-X camera (old/apex)", "Ape-X camera (new/apex)"}


@pytest.fixture()
def figures(monkeypatch):
    """Every matplotlib figure the report saves, by file name, kept for a look at its labels and legend."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    seen: dict[str, Figure] = {}
    real = Figure.savefig

    def spy(self, fname, *args, **kwargs):
        seen[Path(fname).name] = self
        return real(self, fname, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", spy)
    return seen


def legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None, ax.get_title()
    return [t.get_text() for t in legend.get_texts()]


def assert_legend_beside_the_data(fig, ax) -> None:
    """The legend right of the axes, inside the figure: a baseline line spans the axes' whole width, so
    a legend inside them always hides part of one."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    renderer = FigureCanvasAgg(fig).get_renderer()  # pyplot closed the figure: a canvas of its own
    fig.draw(renderer)
    box, axes = ax.get_legend().get_window_extent(renderer), ax.get_window_extent(renderer)
    assert box.x0 >= axes.x1, f"{ax.get_title()}: the legend overlaps the axes"
    assert box.x1 <= fig.bbox.x1 + 1 and box.y0 >= fig.bbox.y0 - 1, f"{ax.get_title()}: the legend is cut off"


@pytest.mark.slow
def test_report_figures_name_units_and_keep_their_legend_off_the_data(runs, tmp_path, figures):
    camera, snn, given = runs
    make_report([camera, snn], tmp_path / "out", last_k=3, baseline_json=given, evaluate_fn=no_sumo)
    assert set(figures) >= {"reward.png", "delay.png", "queue.png", "delay_vs_time.png"}
    units = {"delay.png": ("(s", "fixed-time: 40 s"), "delay_vs_time.png": ("(s", "fixed-time: 40 s"),
             "queue.png": ("(vehicles", "fixed-time: 5 veh"),
             # the reward's own name and scale (the runs' config: the default delay_drop x 1); 3 digits
             "reward.png": ("(reward delay_drop x 1)", "max-pressure: -0.1")}
    for name, (unit, baseline) in units.items():
        fig = figures[name]
        ax = fig.axes[0]
        assert unit in ax.get_ylabel(), (name, ax.get_ylabel())
        assert ax.get_xlabel() in ("evaluation epoch", "training wall-clock time (minutes)"), name
        texts = legend_texts(ax)
        assert texts[:2] == ["A3C camera", "A3C SNN"] and baseline in texts, (name, texts)
        assert_legend_beside_the_data(fig, ax)
        if ax.get_xlabel() == "evaluation epoch":  # whole epochs on the axis, not 1.5, 2.5
            lo, hi = ax.get_xlim()
            ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
            assert ticks and all(float(t).is_integer() for t in ticks), (name, ticks)
        # a curve of a few epochs marks its points (a run of one epoch is a dot)
        assert all(line.get_marker() == "o" for line in ax.get_lines()[:2]), name
    # the delay spans 3..90 s: log scale, said once inside the unit's parentheses
    assert figures["delay.png"].axes[0].get_ylabel() == "mean waiting time per vehicle (s, log scale)"


@pytest.mark.slow
def test_network_report_figures_name_units_and_the_map_says_what_it_shows(tmp_path, figures):
    seeds = [2000, 2001]
    run = network_run(tmp_path / "grid", seeds)
    base = [{"controller": "actuated", "seed": s, "mean_queue": 3.0, "mean_waiting_time": 15.0, "mean_reward": -0.3,
             "mean_delay": 32.0, "mean_trip_duration": 130.0, "throughput_per_hour": 590.0, "vehicles_pending": 0,
             "teleports": 0, "signals": [{"tls_id": t, "mean_queue": 3.0} for t in ("A0", "A1", "B0", "B1")]}
            for s in seeds]
    given = tmp_path / "base.json"
    given.write_text(json.dumps(base))
    make_report([run], tmp_path / "out", last_k=2, baselines=["actuated"], baseline_json=given, evaluate_fn=no_sumo)
    for name in ("network_delay.png", "network_delay_vs_time.png"):
        fig = figures[name]
        ax = fig.axes[0]
        assert ax.get_ylabel() == "network delay per trip (s)"
        assert "actuated: 32 s" in legend_texts(ax), legend_texts(ax)
        assert_legend_beside_the_data(fig, ax)
    fig = figures["map.png"]
    title = fig.get_suptitle().replace("\n", " ")  # wrapped to the figure's width
    assert "last 2 evaluated epochs" in title and "same seeds" in title, title
    colorbars = [ax.get_ylabel().replace("\n", " ") for ax in fig.axes if ax.get_ylabel()]
    assert colorbars == ["mean queue (halted vehicles on the signal's incoming lanes)"]
    panels = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in panels] == ["A3C camera  (all 4 signals)", "actuated  (all 4 signals)"]
    for ax in panels:  # a scale bar in metres on every panel
        assert any(t.get_gid() == "scale_bar_label" and t.get_text().endswith(" m") for t in ax.texts), ax.get_title()
