"""`bench scale`: synthetic actors against the real learner over tcp loopback. No SUMO.

The end-to-end test runs the command as a user would (launch/bench.py, a subprocess), tiny: 1 and
2 actors, 2 s each, both algorithms, on the smallest config. At that load the learner keeps up, so
every actor must be heard, every message applied, and nothing dropped: a canned message the learner
rejected (a wrong parameter name, a missing learner incarnation, a stale or duplicate seq, an
Ape-X reference to a frame it never got) shows up as drops, skips or missing updates here.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dist_tlc.tools import bench_scale

ROOT = Path(__file__).resolve().parent.parent
ROW_FIELDS = ("actors", "offered_per_s", "sent_per_s", "ingested_per_s", "applied_per_s", "updates_per_s",
              "staleness_mean", "staleness_max", "dropped", "dropped_stale", "dropped_bad", "seq_gaps",
              "learner_cpu_percent", "learner_loop_cpu_percent", "actors_cpu_cores", "broadcasts_per_s",
              "param_message_bytes", "subscribers", "broadcast_bytes_per_s", "window_s")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("scale") / "scale.json"
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "bench.py"), "scale", "--config", "smoke",
                           "--actors", "1,2", "--seconds", "2", "--warmup", "0.5", "--json", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return {"json": json.loads(out.read_text()), "stdout": proc.stdout}


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_learner_takes_every_synthetic_actors_messages(tiny, algo):
    res = tiny["json"]["algos"][algo]
    rows = res["rows"]
    assert [r["actors"] for r in rows] == [1, 2]
    for r in rows:
        missing = [k for k in ROW_FIELDS if k not in r]
        assert not missing, f"{algo} row for {r['actors']} actors lacks {missing}"
        n = r["actors"]
        assert r["actors_heard_in_window"] == n and r["ingested_per_actor_min"] >= 1, r
        assert r["dropped"] == {} and r["dropped_bad"] == 0 and r["dropped_stale"] == 0, r["dropped"]
        assert r["seq_gaps"] == 0 and r["replay_skipped"] == 0 and r["send_timeouts"] == 0, r
        assert r["updates_per_s"] > 0, r
        # nothing dropped, so everything ingested was applied; at this load the learner keeps up
        assert r["applied_per_s"] == pytest.approx(r["ingested_per_s"])
        assert r["ingested_per_s"] >= 0.5 * r["offered_per_s"], r
        assert r["sent_per_s"] >= 0.5 * r["offered_per_s"], r
        if algo == "a3c":  # one update per gradient
            assert r["updates_per_s"] == pytest.approx(r["applied_per_s"])
            assert r["learner_staleness_mean"] is not None
        assert 0 <= r["staleness_mean"] <= r["staleness_max"] <= 8
        assert r["broadcasts_per_s"] > 0 and r["param_message_bytes"] >= res["param_bytes"]
        assert r["broadcast_bytes_per_s"] == pytest.approx(r["param_message_bytes"] * r["broadcasts_per_s"] * n)
        assert r["learner_cpu_percent"] > 0
    assert res["knee"] is None or res["knee"] in (1, 2)
    assert res["knee_applied"] is None or res["knee_applied"] in (1, 2)
    assert res["peak_updates_per_s"] == max(r["updates_per_s"] for r in rows)


@pytest.mark.slow
def test_json_records_the_machine_and_stdout_the_table(tiny):
    data = tiny["json"]
    assert data["machine"]["nproc"] >= 1 and "code" in data["machine"]
    assert "broadcast_bytes_formula" in data
    for algo in ("a3c", "apex"):
        assert f"{algo}: config smoke" in tiny["stdout"]
    assert tiny["stdout"].count("knee (ingested):") == 2 and tiny["stdout"].count("knee (applied):") == 2


def test_knee_is_the_first_count_below_the_share():
    rows = [{"actors": 1, "offered_per_s": 10, "ingested_per_s": 10},
            {"actors": 2, "offered_per_s": 20, "ingested_per_s": 19},
            {"actors": 4, "skipped": "memory"},
            {"actors": 8, "offered_per_s": 80, "ingested_per_s": 50},
            {"actors": 16, "offered_per_s": 160, "ingested_per_s": 51}]
    assert bench_scale.knee(rows) == 8
    assert bench_scale.knee(rows[:2]) is None
    applied = [{**r, "applied_per_s": r.get("ingested_per_s", 0) / 2} for r in rows]
    assert bench_scale.knee(applied, "applied_per_s") == 1


def test_canned_apex_cycle_repeats_with_valid_references():
    """Three repetitions of the canned episode into a fresh replay: every transition resolves."""
    from dist_tlc.algos.apex import replay_for
    from dist_tlc.algos.core import Signals
    from dist_tlc.policy import network_spec

    cfg = bench_scale.bench_config("apex", "smoke", 0, "runs")
    canned, param_bytes = bench_scale.build_canned(cfg)
    assert canned.kind == "transitions" and canned.serial_span > 0 and param_bytes > 0
    replay = replay_for(cfg, Signals(*network_spec(cfg)))
    added = 0
    for k in range(3 * len(canned.messages)):
        a = canned.arrays_for(k)
        added += replay.add(7, a["frame_serials"], a["frames"], a["obs_refs"], a["next_obs_refs"], a["actions"],
                            a["returns"], a["discounts"], a["dones"], a["priorities"], agents=a["agents"])
    assert replay.skipped == 0
    assert added == 3 * sum(len(arrays["actions"]) for arrays, _ in canned.messages) > 0
    serials = np.concatenate([canned.arrays_for(k)["frame_serials"] for k in range(3 * len(canned.messages))])
    assert (np.diff(serials) > 0).all()


def test_a_bad_config_is_one_error_line():
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "bench.py"), "scale", "--config", "no_such_config",
                           "--actors", "1", "--seconds", "1"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: config file not found: no_such_config") and "Traceback" not in proc.stderr
