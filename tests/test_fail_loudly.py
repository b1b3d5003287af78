"""A run that cannot start is never reported as done; SUMO refusing a user's files is one line.

Issue 16: with files SUMO refuses at load (here a vehicle of an unknown type, which the loader's
checks do not look for), `evaluate` and `train --debug` give one `error:` line and exit 2, and a
distributed run ends with exit status 1 and the actor's error on its final line instead of
restarting dead actors until its budget runs out and saying `done: 0 steps`.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dist_tlc.episodes import format_table

ROOT = Path(__file__).resolve().parent.parent
NET = ROOT / "configs" / "nets" / "four_phase" / "four_phase.net.xml"
pytestmark = pytest.mark.sumo


def bad_scenario(tmp_path: Path) -> Path:
    shutil.copy(NET, tmp_path / "j.net.xml")
    (tmp_path / "j.rou.xml").write_text(
        '<routes>\n  <vType id="car" length="5"/>\n'
        '  <vehicle id="v0" type="nosuch" depart="0"><route edges="N2C C2S"/></vehicle>\n'
        '  <vehicle id="v1" type="car" depart="1"><route edges="W2C C2E"/></vehicle>\n</routes>\n')
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[scenario]\nkind = "files"\nnet_file = "j.net.xml"\nroute_file = "j.rou.xml"\n'
                   'episode_seconds = 100\n[env]\nobservation = "vector"\n[train]\neval_every_episodes = 0\n')
    return cfg


def run(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.slow
def test_sumo_refusing_the_files_is_one_line_in_evaluate_and_debug(tmp_path):
    cfg = bad_scenario(tmp_path)
    for args in (["launch/evaluate.py", "--config", str(cfg), "--controller", "max-pressure", "--episodes", "1"],
                 ["launch/train.py", "--config", str(cfg), "--debug", "--max-steps", "10",
                  "--run-dir", str(tmp_path / "dbg")]):
        proc = run(*args)
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
        last = proc.stderr.strip().splitlines()[-1]
        assert last.startswith("error: SUMO could not load") and "j.rou.xml" in last and "'nosuch'" in last, last


@pytest.mark.slow
def test_a_distributed_run_whose_actors_cannot_start_fails_with_their_error(tmp_path):
    cfg = bad_scenario(tmp_path)
    t0 = time.monotonic()
    proc = run("launch/train.py", "--config", str(cfg), "--workers", "2", "--max-minutes", "2",
               "--run-dir", str(tmp_path / "run"))
    took = time.monotonic() - t0
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-3000:])
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("error: actor") and "before its first decision" in last and "'nosuch'" in last, last
    assert took < 90, f"it should stop after {3} failed starts, not run out its 2-minute budget ({took:.0f} s)"
    from dist_tlc.events import read_events
    failed = read_events(tmp_path / "run", ["failed"])
    assert len(failed) == 1 and "'nosuch'" in failed[0]["why"]
    restarts = read_events(tmp_path / "run", ["restart"])
    assert restarts and all("'nosuch'" in e["last_error"] for e in restarts)
    assert read_events(tmp_path / "run", ["done"])[0]["steps"] == 0


@pytest.mark.slow
def test_no_decision_within_the_startup_timeout_fails_the_run(tmp_path):
    proc = run("launch/train.py", "--config", "configs/smoke.toml", "--workers", "1", "--max-minutes", "2",
               "--set", "transport.startup_timeout_seconds=1.0", "--run-dir", str(tmp_path / "run"))
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "no decision from any actor in the first 1 s" in proc.stderr.strip().splitlines()[-1]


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
