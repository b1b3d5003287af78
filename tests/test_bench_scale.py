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

from dist_tlc.tools.bench import scale as bench_scale

ROOT = Path(__file__).resolve().parent.parent
ROW_FIELDS = ("actors", "offered_per_s", "sent_per_s", "ingested_per_s", "applied_per_s", "updates_per_s",
              "staleness_mean", "staleness_max", "dropped", "dropped_stale", "dropped_bad", "seq_gaps",
              "learner_cpu_percent", "learner_loop_cpu_percent", "actors_cpu_cores", "broadcasts_per_s",
              "param_message_bytes", "subscribers", "broadcast_bytes_per_s", "window_s")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("scale") / "scale.json"
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "bench.py"), "scale", "--config", "smoke",
                           "--actors", "1,2", "--seconds", "2", "--warmup", "0.5", "--bare-seconds", "0.5",
                           "--json", str(out)],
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
        assert r["forwarder"] is False and r["subscribers"] == n
        assert r["learner_param_peers"] == n, r["learner_param_peers"]  # one subscription per actor, counted by the PUB
        assert r["learner_cpu_percent"] > 0
        assert r["bare_updates_per_s"] > 0 and r["bare_calls"] >= 3
        assert r["efficiency"] == pytest.approx(_efficiency(algo, r))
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
    from dist_tlc.algos.core import SignalSpecs
    from dist_tlc.policy import network_spec

    cfg = bench_scale.sweep_config("apex", "smoke", 0, "runs")
    canned, param_bytes = bench_scale.build_canned(cfg)
    assert canned.kind == "transitions" and canned.serial_span > 0 and param_bytes > 0
    replay = replay_for(cfg, SignalSpecs(*network_spec(cfg)))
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


def test_set_reaches_the_sweeps_config_and_a_bad_one_is_one_error_line():
    from dist_tlc.tools.bench.scale import sweep_config
    cfg = sweep_config("a3c", None, 0, "runs", {"a3c.accumulate": 16})
    assert cfg.a3c.accumulate == 16 and cfg.train.algo == "a3c"
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "bench.py"), "scale", "--algo", "a3c",
                           "--set", "a3c.accumulate=0", "--actors", "1", "--seconds", "1"],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and "a3c.accumulate" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


def _efficiency(algo: str, r: dict) -> float:
    """The efficiency column recomputed from a row's own measured rates."""
    if algo == "a3c":
        return r["applied_per_s"] / min(r["offered_per_s"], r["bare_updates_per_s"])
    return r["updates_per_s"] / r["bare_updates_per_s"]


def test_efficiency_is_the_learner_rate_over_what_it_could_do():
    a3c = {"offered_per_s": 100.0, "applied_per_s": 45.0, "updates_per_s": 45.0}
    assert bench_scale.efficiency("gradients", {**a3c, "bare_updates_per_s": 50.0}) == pytest.approx(0.9)
    assert bench_scale.efficiency("gradients", {**a3c, "bare_updates_per_s": 500.0}) == pytest.approx(0.45)
    apex = {"offered_per_s": 100.0, "applied_per_s": 100.0, "updates_per_s": 18.0}
    assert bench_scale.efficiency("transitions", {**apex, "bare_updates_per_s": 20.0}) == pytest.approx(0.9)
    assert bench_scale.efficiency("transitions", apex) is None  # no bare loop, no column


@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_bare_loop_times_the_real_core(algo):
    cfg = bench_scale.sweep_config(algo, "smoke", 0, "runs")
    canned, _ = bench_scale.build_canned(cfg)
    bare = bench_scale.bare_loop(cfg, canned, 0.1)
    assert bare["bare_calls"] >= 3 and bare["bare_s"] >= 0.1
    assert bare["bare_updates_per_s"] == pytest.approx(bare["bare_calls"] / bare["bare_s"])
    assert bare["bare_cpu_percent"] > 0


def test_bare_loop_fails_on_a_message_the_core_rejects():
    """A bare figure from a gradient the core drops would time nothing: it must fail instead."""
    cfg = bench_scale.sweep_config("a3c", "smoke", 0, "runs")
    canned, _ = bench_scale.build_canned(cfg)
    arrays, meta = canned.messages[0]
    wrong = bench_scale.Canned(canned.kind, [({f"not_{k}": v for k, v in arrays.items()}, meta)])
    with pytest.raises(RuntimeError, match="dropped the canned gradients message: shape"):
        bench_scale.bare_loop(cfg, wrong, 0.1)


@pytest.mark.parametrize("forwarder, peers", [(True, 1), (False, 3)])
def test_forwarder_makes_one_host_one_learner_peer(forwarder, peers):
    """One synthetic actor process with 3 actors against a bare LearnerEndpoint (no learner, no
    torch): with the forwarder the learner's PUB has 1 peer, without it 3; either way every actor
    gets the parameters and is heard."""
    import multiprocessing as mp
    import os
    import time

    from dist_tlc.transport import LearnerEndpoint, Message

    canned = bench_scale.Canned("gradients", [({"w": np.zeros(4, np.float32)}, {"steps": 1})])
    ctx = mp.get_context("spawn")
    stop, results = ctx.Event(), ctx.Queue()
    counts = ctx.Array("q", 6, lock=False)
    with LearnerEndpoint("fwd-test") as ep:
        spec = {"run_id": "fwd-test", "data_address": ep.data_address, "param_address": ep.param_address,
                "rate": 20.0, "sndhwm": 4, "seed": 0, "parent_pid": os.getpid(), "forwarder": forwarder}
        proc = ctx.Process(target=bench_scale.actor_process_main, args=(spec, canned, [0, 1, 2], counts, stop, results),
                           daemon=True)
        proc.start()
        heard: set[int] = set()
        seen_peers = 0
        try:
            deadline, version = time.monotonic() + 30, 0
            while time.monotonic() < deadline and (len(heard) < 3 or seen_peers != peers):
                version += 1
                ep.publish(Message("params", "fwd-test", -1, version, {"learner": "L"}, {"w": np.zeros(4, np.float32)}))
                msg = ep.recv(100)
                while msg is not None:
                    heard.add(msg.actor_id)
                    msg = ep.recv(0)
                seen_peers = ep.param_peers()
            time.sleep(0.3)  # a fourth peer (each actor straight to the learner besides the forwarder) would show now
            assert heard == {0, 1, 2}, heard
            assert ep.param_peers() == peers
        finally:
            stop.set()
            reports = results.get(timeout=20)
            proc.join(10)
            if proc.is_alive():
                proc.kill()
    assert sorted(r["actor_id"] for r in reports) == [0, 1, 2]
    assert all(r["error"] == "" and r["params_received"] >= 1 and r["sent"] >= 1 for r in reports), reports


@pytest.mark.slow
def test_forwarder_sweep_on_one_host_reports_one_learner_peer(tmp_path):
    """The command in forwarder mode, every actor on one host: the row says 1 learner peer (not 3),
    broadcast bytes/s counted once per host, every actor heard, and bare/s and efficiency that
    follow from the row's own rates."""
    out = tmp_path / "fwd.json"
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "bench.py"), "scale", "--config", "smoke",
                           "--algo", "a3c", "--actors", "3", "--processes", "1", "--forwarder", "--seconds", "1.5",
                           "--warmup", "0.3", "--bare-seconds", "0.3", "--json", str(out)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = json.loads(out.read_text())
    assert data["forwarder"] is True and data["processes"] == 1
    (r,) = data["algos"]["a3c"]["rows"]
    assert r["forwarder"] is True and r["processes"] == 1 and r["subscribers"] == 1
    assert r["learner_param_peers"] == 1, r["learner_param_peers"]
    assert r["actors_heard_in_window"] == 3 and r["dropped_bad"] == 0 and r["seq_gaps"] == 0, r
    assert r["broadcasts_per_s"] > 0
    assert r["broadcast_bytes_per_s"] == pytest.approx(r["param_message_bytes"] * r["broadcasts_per_s"])
    assert r["bare_updates_per_s"] > 0
    assert r["efficiency"] == pytest.approx(_efficiency("a3c", r))
    header = next(line for line in proc.stdout.splitlines() if "offered/s" in line)
    assert "peers" in header and "bare/s" in header and "eff" in header
    assert "each one host with a ParamForwarder" in proc.stdout


@pytest.mark.parametrize("bad, what", [(["--bare-seconds", "-1"], "--bare-seconds"),
                                       (["--processes", "0"], "--processes")])
def test_a_bad_number_is_named(bad, what):
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "bench.py"), "scale", "--actors", "1", *bad],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("bench.py scale: error: argument") and what in last, proc.stderr
    assert "Traceback" not in proc.stderr


def test_ingest_timer_takes_every_batch_through_the_real_learner():
    from dist_tlc.tools.bench.ingest import measure_ingest
    r = measure_ingest(capacity=5000, full=True, batches=80)  # 64 interleaved actors: frames must outlive a round
    assert r["batches"] == r["accepted"] == 80 and r["dropped"] == {} and r["replay_skipped"] == 0, r
    assert 0 < r["decode_ms"] <= r["recv_ms"] and 0 < r["on_message_ms"] <= r["handle_ms"]
    assert r["ingest_ms_per_batch"] == pytest.approx(r["recv_ms"] + r["handle_ms"])
    assert r["update_ms"] > 0 and set(r["core_left_for_updates"]) == {16, 32, 64}
