"""The evaluate command: the rows, summaries and table it prints (dist_tlc/episodes.py, no SUMO),
and `dist-tlc evaluate` (launch/evaluate.py) end to end."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dist_tlc.episodes import format_table, metric_names, summarize

ROOT = Path(__file__).resolve().parents[1]
EPISODE_KEYS = ("mean_queue", "mean_waiting_time", "mean_time_loss", "vehicles_finished", "vehicles_unfinished",
                "vehicles_pending", "mean_reward", "teleports", "switches", "decisions")


def rows(controller, waits):
    return [{"controller": controller, "seed": i, "mean_waiting_time": w, "teleports": 0, "sim_error": "x" * (i == 9)}
            for i, w in enumerate(waits)]


def test_summarize_gives_mean_and_sample_std_of_every_metric():
    s = summarize(rows("a", [2.0, 4.0, 6.0]))
    assert set(s) == {"mean_waiting_time", "teleports"}, "controller, seed and sim_error are not metrics"
    assert s["mean_waiting_time"] == pytest.approx((4.0, 2.0))
    assert summarize(rows("a", [3.0]))["mean_waiting_time"] == (3.0, 0.0)


def test_format_table_aligns_mean_and_std_per_controller():
    table = format_table({"fixed-time": rows("fixed-time", [9.0, 11.0]), "actuated": rows("actuated", [3.25])})
    lines = table.splitlines()
    assert len({len(line) for line in lines}) == 1, "every line has the same width"
    assert [c.strip() for c in lines[0].split("|")[1:3]] == ["metric (mean ± std over episodes)", "fixed-time (n=2)"]
    assert set(lines[1]) <= set("|-:")
    wait = next(line for line in lines if line.startswith("| mean_waiting_time"))
    assert "10.00 ± 1.41" in wait and "3.25 ± 0.00" in wait
    assert metric_names(rows("a", [1.0])) == ["mean_waiting_time", "teleports"]


def test_format_table_marks_a_metric_a_controller_lacks():
    table = format_table({"a": [{"controller": "a", "x": 1.0}], "b": [{"controller": "b", "y": 2.0}]})
    assert [[c.strip() for c in line.split("|")[1:-1]] for line in table.splitlines()[2:]] == [
        ["x", "1.00 ± 0.00", "-"], ["y", "-", "2.00 ± 0.00"]]


def test_format_table_shows_the_mean_share_of_each_green():
    a = [{"controller": "a", "x": 1.0, "green_share": [0.25, 0.75, 0.0]},
         {"controller": "a", "x": 1.0, "green_share": [0.75, 0.25, 0.0]}]
    table = format_table({"a": a, "b": [{"controller": "b", "x": 2.0}]})
    cells = [c.strip() for c in table.splitlines()[-1].split("|")[1:4]]
    assert cells == ["green_share (per phase)", "50/50/0%", "-"]
    assert len({len(line) for line in table.splitlines()}) == 1, "every line has the same width"
    assert metric_names(a) == ["x"], "a list is not a metric"


def cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch" / "evaluate.py"), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_a_table_never_shows_an_episode_cut_short_by_an_error():
    ok = {"controller": "mp", "seed": 1, "mean_waiting_time": 12.0, "decisions": 200, "sim_error": ""}
    cut = {"controller": "mp", "seed": 2, "mean_waiting_time": 0.0, "decisions": 1,
           "sim_error": "Vehicle 't1' has no valid route."}
    table = format_table({"mp": [ok, cut]})
    assert "mp (n=1, 1 cut short)" in table
    assert "12.00 ± 0.00" in table and "6.00" not in table  # the mean is over the complete episode only
    assert "seed 2, cut short by a SUMO error after 1 decisions: Vehicle 't1' has no valid route." in table
    only_cut = format_table({"mp": [cut]})
    assert "0.00 ± 0.00" not in only_cut and "(n=0, 1 cut short)" in only_cut


@pytest.mark.slow
@pytest.mark.sumo
def test_cli_runs_fixed_time_on_smoke_and_writes_json_rows(tmp_path):
    out = tmp_path / "rows.json"
    proc = cli("--config", "configs/smoke.toml", "--controller", "fixed-time", "--episodes", "2", "--seed", "11",
               "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())
    assert [(r["controller"], r["seed"]) for r in rows] == [("fixed-time", 11), ("fixed-time", 12)]
    for r in rows:
        assert all(k in r for k in EPISODE_KEYS), r
        assert r["decisions"] == 200 // 5
        assert len(r["green_share"]) == 2 and sum(r["green_share"]) == pytest.approx(1.0)
        assert abs(r["green_share"][0] - 0.5) <= 0.1, "fixed-time gives both greens the same time"
    assert proc.stderr.count("episode ") == 2, proc.stderr
    assert "| mean_waiting_time" in proc.stdout and "fixed-time (n=2)" in proc.stdout


@pytest.mark.slow
@pytest.mark.sumo
def test_cli_compares_controllers_in_one_table(tmp_path):
    proc = cli("--config", "configs/smoke.toml", "--controller", "max-pressure,random", "--controller", "actuated",
               "--episodes", "1", "--set", "scenario.episode_seconds=100", "--set", "env.observation='vector'")
    assert proc.returncode == 0, proc.stderr
    header = proc.stdout.splitlines()[0]
    assert "max-pressure (n=1)" in header and "random (n=1)" in header and "actuated (n=1)" in header
    decisions = next(line for line in proc.stdout.splitlines() if line.startswith("| decisions "))
    assert [c.strip() for c in decisions.split("|")[2:5]] == ["20.00 ± 0.00"] * 3


@pytest.mark.slow
@pytest.mark.sumo
def test_cli_sumo_log_keeps_the_warnings_that_say_why_vehicles_teleported(tmp_path):
    """Holding one green of the heavy-left junction with a 30 s teleport time: the log of each seed
    names the teleported vehicles and their reason; the rows count them as blocked. The folders are
    given relative to the working directory, as a user types them: the isolated engine's SUMO runs
    elsewhere, so they must reach it resolved (they once did not, and SUMO refused to start)."""
    out, logs, trips = tmp_path / "rows.json", tmp_path / "logs", tmp_path / "trips"
    proc = cli("--config", str(ROOT / "configs/four_phase_heavy_left_baselines.toml"), "--controller", "fixed-time:100000",
               "--episodes", "2", "--seed", "5", "--set", "scenario.episode_seconds=300",
               "--set", "env.time_to_teleport=30", "--sumo-log", "logs", "--tripinfo", "trips", "--json", "rows.json",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())
    assert sorted(p.name for p in (logs / "fixed-time_100000").iterdir()) == ["network.log", "seed5.log", "seed6.log"]
    assert sorted(p.name for p in (trips / "fixed-time_100000").iterdir()) == ["seed5.xml", "seed6.xml"]
    for r in rows:
        text = (logs / "fixed-time_100000" / f"seed{r['seed']}.log").read_text()
        teleported = [line for line in text.splitlines() if line.startswith("Warning: Teleporting vehicle")]
        assert r["teleports_blocked"] > 0 and len(teleported) == r["teleports"], (r["teleports"], text[-2000:])


@pytest.mark.slow
@pytest.mark.parametrize("args, message", [
    (("--config", "no/such.toml", "--controller", "fixed-time"), "config file not found"),
    (("--controller", "fixed-time", "--set", "env.delta_t=2"), "env.yellow_time"),
    (("--controller", "greedy"), "unknown controller 'greedy'"),
    (("--controller", "checkpoint:model.pt"), "no such file or run directory"),
    (("--controller", "actuated", "--set", "scenario.kind='files'", "--set", "scenario.sumocfg='/no/x.sumocfg'"),
     "x.sumocfg"),
])
def test_cli_bad_input_is_one_line_and_exit_code_2(args, message):
    proc = cli(*args)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.sumo
def test_evaluating_baselines_never_imports_torch(tmp_path):
    """`dist-tlc evaluate` with baselines only runs without torch (2 s of a core to import, in every
    evaluate process); a checkpoint controller imports it when asked for."""
    code = ("import sys\nfrom dist_tlc.commands.cli import main\n"
            f"rc = main(['evaluate', '--config', 'smoke', '--controller', 'max-pressure,fixed-time', '--episodes', '1',"
            f" '--json', {str(tmp_path / 'rows.json')!r}])\n"
            "assert rc in (0, None), rc\nprint('torch' in sys.modules)\n"
            "from dist_tlc.episodes import make_controller\nfrom dist_tlc.config import load_config\n"
            "try:\n    make_controller('checkpoint:' + sys.argv[1], load_config('configs/smoke.toml'))\n"
            "except Exception:\n    pass\nprint('torch' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "none.pt")], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-2:] == ["False", "True"], out.stdout[-500:]
    assert len(json.loads((tmp_path / "rows.json").read_text())) == 2
