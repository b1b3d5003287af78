"""dist_tlc.tools.soak's pure parts on hand-made samples (no SUMO, no training, no torch); every
expected number is worked out by hand in the comment next to it."""
from __future__ import annotations

import math

import pytest

from dist_tlc.tools.soak import (MIB, ProcInfo, SoakError, clock_lag, descendants, kill_schedule, killable,
                                 match_comebacks, match_restart_lines, memory_summary, parse_range, parse_stat,
                                 rate_between, render_md, restarts_needed, role_of, role_totals, run_events,
                                 throughput_around, update_accounting, verdict)

# metrics.csv rows every 10 s: 20 decisions/s, a kill at t = 100 s, 5/s for the 10 s the victim
# restarts, then 20/s again.  S(t): 0 at 0, 2000 at 100, 2050 at 110, 3050 at 160, 3850 at 200.
TIMES = [float(t) for t in range(0, 210, 10)]
STEPS = [20.0 * t if t <= 100 else (2000 + 5 * (t - 100) if t <= 110 else 2050 + 20 * (t - 110)) for t in TIMES]


def test_rows_are_what_the_comment_says():
    assert STEPS[TIMES.index(100.0)] == 2000 and STEPS[TIMES.index(110.0)] == 2050
    assert STEPS[TIMES.index(160.0)] == 3050 and STEPS[-1] == 3850


def test_throughput_before_and_after_a_kill_on_a_row():
    tp = throughput_around(TIMES, STEPS, 100.0, window_s=60.0)
    assert tp["before"] == pytest.approx(20.0)  # (2000 - 800) / 60
    assert tp["after"] == pytest.approx(17.5)  # (3050 - 2000) / 60
    assert tp["ratio"] == pytest.approx(0.875)
    assert tp["before_s"] == tp["after_s"] == 60.0


def test_throughput_between_rows_interpolates():
    tp = throughput_around(TIMES, STEPS, 105.0, window_s=60.0)
    # S(105) = 2000 + 5*5 = 2025, S(45) = 900, S(165) = 3050 + 20*5 = 3150
    assert tp["before"] == pytest.approx((2025 - 900) / 60)  # 18.75
    assert tp["after"] == pytest.approx((3150 - 2025) / 60)  # 18.75
    assert tp["ratio"] == pytest.approx(1.0)


def test_throughput_window_clipped_to_the_rows():
    # before [-40, 20]: only 20 of 60 s have rows (< half): no figure
    tp = throughput_around(TIMES, STEPS, 20.0, window_s=60.0)
    assert tp["before"] is None and tp["ratio"] is None and tp["before_s"] == 20.0
    assert tp["after"] == pytest.approx(20.0)  # [20, 80] is all before the kill's dip
    # after [170, 230]: 30 of 60 s covered (exactly half): the rate over [170, 200] = 20/s
    rate, covered = rate_between(TIMES, STEPS, 170.0, 230.0)
    assert covered == 30.0 and rate == pytest.approx(20.0)


def test_clock_lag_is_the_median():
    # the file was written at soak times 15.2, 25.9, 35.2 with rows of time_s 10, 20, 30: lags 5.2, 5.9, 5.2
    assert clock_lag([(15.2, 10.0), (25.9, 20.0), (35.2, 30.0)]) == pytest.approx(5.2)
    assert clock_lag([]) is None


def _sample(t: float, learner: float, actors: list[tuple[int, float]], other: float = 0.0) -> dict:
    procs = [{"pid": 1, "name": "dtlc-learner", "role": "learner", "rss": int(learner * MIB)}]
    procs += [{"pid": pid, "name": f"dtlc-actor-{i}", "role": "actors", "rss": int(v * MIB)}
              for i, (pid, v) in enumerate(actors)]
    if other:
        procs.append({"pid": 9, "name": "python", "role": "other", "rss": int(other * MIB)})
    return {"t": t, "procs": procs}


# learner 500 -> 600 (warm-up ends at 60 s) -> 650 -> 640 MiB; actor pid 12 killed between 60 and 120 s,
# its replacement (pid 13) starts small
SAMPLES = [_sample(0.0, 500, [(11, 300), (12, 300)], other=12),
           _sample(60.0, 600, [(11, 400), (12, 410)], other=12),
           _sample(120.0, 650, [(11, 405), (13, 250)]),
           _sample(180.0, 640, [(11, 420), (13, 380)])]


def test_memory_per_role_and_growth():
    m = memory_summary(SAMPLES, warmup_s=60.0, allowance_bytes=0, tolerance_bytes=64 * MIB)
    assert m["roles"]["learner"] == {"start": 500 * MIB, "warm": 600 * MIB, "max": 650 * MIB, "end": 640 * MIB}
    # actors summed: 600, 810, 655, 800
    assert m["roles"]["actors"] == {"start": 600 * MIB, "warm": 810 * MIB, "max": 810 * MIB, "end": 800 * MIB}
    assert m["roles"]["other"]["end"] == 12 * MIB  # last sample it was in
    lc = m["checks"]["learner"]
    assert lc["growth"] == 50 * MIB and lc["ok"]  # the peak, not the end: 650 - 600 <= 0 + 64
    # slope over (60, 600), (120, 650), (180, 640): sum (t-120)(v-630) / sum (t-120)^2 = (1800 + 600) / 7200 MiB/s
    assert lc["slope_mib_per_hour"] == pytest.approx(2400 / 7200 * 3600)
    ac = m["checks"]["actor"]
    assert ac["warm"] == 410 * MIB and ac["max_after_warmup"] == 420 * MIB and ac["growth"] == 10 * MIB and ac["ok"]


def test_memory_growth_beyond_the_limit_is_flagged():
    m = memory_summary(SAMPLES, warmup_s=60.0, allowance_bytes=0, tolerance_bytes=32 * MIB)
    assert not m["checks"]["learner"]["ok"]  # 50 > 32
    assert m["checks"]["actor"]["ok"]  # 10 <= 32
    # a replay of 20 MiB (Ape-X) may fill after the warm-up: 50 <= 20 + 32, but not 50 <= 16 + 32
    assert memory_summary(SAMPLES, 60.0, allowance_bytes=20 * MIB, tolerance_bytes=32 * MIB)["checks"]["learner"]["ok"]
    assert not memory_summary(SAMPLES, 60.0, allowance_bytes=16 * MIB, tolerance_bytes=32 * MIB)["checks"]["learner"]["ok"]
    assert not memory_summary(SAMPLES, 60.0, allowance_bytes=0, tolerance_bytes=5 * MIB)["checks"]["actor"]["ok"]


def test_role_totals_skip_vanished_processes():
    s = _sample(0.0, 100, [(11, 50), (12, 70)])
    s["procs"][2]["rss"] = None  # gone between listing and reading
    assert role_totals(s) == {"learner": 100 * MIB, "actors": 50 * MIB}


def test_update_accounting_a3c_lost_is_contributions_minus_updates():
    done = {"steps": 5000, "episodes": 25, "updates": 300, "seconds": 180.0, "dropped": {"stale": 3, "duplicate": 1}}
    counters = {"steps": 5000, "episodes": 25, "updates": 300, "contributions": {"0": 160, "1": 140}}
    u = update_accounting(counters, "a3c", done)
    assert u["contributions_sum"] == 300 and u["lost"] == 0 and u["final_matches_done"]
    assert u["dropped_total"] == 4
    counters_bad = {**counters, "contributions": {"0": 160, "1": 141}}
    assert update_accounting(counters_bad, "a3c", done)["lost"] == 1  # 301 - 300
    older = {**counters, "updates": 250, "steps": 4200}  # an older checkpoint than the 'done' event
    assert not update_accounting(older, "a3c", done)["final_matches_done"]


def test_update_accounting_apex_has_no_lost_check():
    u = update_accounting({"steps": 10, "episodes": 0, "updates": 7, "contributions": {"0": 3}}, "apex", None,
                          inserted=96)
    assert u["lost"] is None and u["transitions"] == 96 and u["contributions_sum"] == 3
    assert update_accounting(None, "a3c", None)["checkpoint"] is False


T0 = 1767607200.0  # 2026-01-05T10:00:00 UTC
EVENTS = [
    {"event": "start", "wall": T0, "run_id": "abc", "algo": "a3c", "mode": "distributed", "workers": 2},
    {"event": "restart", "wall": T0 + 61, "process": "dtlc-actor-1", "actor_id": 1, "why": "exited with code -9",
     "exit_code": -9, "restarts_in_window": 1},
    {"event": "restart", "wall": T0 + 120, "process": "dtlc-actor-0", "actor_id": 0, "why": "silent for 60 s",
     "exit_code": None, "restarts_in_window": 1},
    {"event": "gave_up", "wall": T0 + 150, "process": "dtlc-evaluator", "actor_id": -1, "why": "exited with code -9",
     "exit_code": -9, "restarts_in_window": 5},
    {"event": "done", "wall": T0 + 185, "steps": 5000, "episodes": 25, "updates": 300, "seconds": 180.2,
     "dropped": {"stale": 3, "duplicate": 1}, "seq_gaps": 2},
]


def test_run_events():
    log = run_events(EVENTS)
    r = log["restarts"]
    assert [x["name"] for x in r] == ["dtlc-actor-1", "dtlc-actor-0"]
    assert r[0]["exit_code"] == -9 and r[1]["exit_code"] is None and r[1]["why"] == "silent for 60 s"
    assert r[1]["wall"] - r[0]["wall"] == 59.0
    assert [x["name"] for x in log["left_down"]] == ["dtlc-evaluator"]
    assert log["done"] == {"steps": 5000, "episodes": 25, "updates": 300, "seconds": 180.2,
                           "dropped": {"stale": 3, "duplicate": 1}, "seq_gaps": 2}
    older = [{**e, "seq_gaps": None} if e["event"] == "done" else e for e in EVENTS]
    assert run_events(older)["done"]["seq_gaps"] is None
    none_dropped = [{**e, "dropped": {}} if e["event"] == "done" else e for e in EVENTS]
    assert run_events(none_dropped)["done"]["dropped"] == {}
    assert run_events(EVENTS[:1])["done"] is None


def test_events_round_trip_through_a_run_directory(tmp_path):
    from dist_tlc.events import append_event, read_events
    for e in EVENTS:
        append_event(tmp_path, e["event"], **{k: v for k, v in e.items() if k not in ("event", "wall")})
    with open(tmp_path / "events.jsonl", "a") as f:
        f.write('{"event": "restart", "wall": 1')  # a line being written as the soak reads
    back = read_events(tmp_path)
    assert [e["event"] for e in back] == [e["event"] for e in EVENTS]
    assert run_events(back)["done"]["dropped"] == {"stale": 3, "duplicate": 1}
    assert [e["process"] for e in read_events(tmp_path, ["restart"])] == ["dtlc-actor-1", "dtlc-actor-0"]


KILLS = [{"n": 1, "t": 60.0, "name": "dtlc-actor-1", "pid": 12},
         {"n": 2, "t": 120.0, "name": "dtlc-actor-1", "pid": 13},
         {"n": 3, "t": 180.0, "name": "dtlc-actor-0", "pid": 11}]
SIGHTINGS = [{"t": 1.0, "name": "dtlc-actor-0", "pid": 11}, {"t": 1.0, "name": "dtlc-actor-1", "pid": 12},
             {"t": 64.5, "name": "dtlc-actor-1", "pid": 13}, {"t": 126.0, "name": "dtlc-actor-1", "pid": 14}]


def test_comebacks_need_the_same_name_on_a_new_pid_after_the_kill():
    back = match_comebacks(KILLS, SIGHTINGS)
    assert [b["pid"] if b else None for b in back] == [13, 14, None]  # actor 0 never came back
    # a victim first seen in the very tick it is killed is not its own replacement
    just_up = [{"t": 60.0, "name": "dtlc-actor-1", "pid": 12}]
    assert match_comebacks(KILLS[:1], just_up) == [None]


def test_restart_lines_are_used_once_each():
    lines = [{"t": 60.5, "name": "dtlc-actor-1"}, {"t": 121.5, "name": "dtlc-actor-1"}]
    got = match_restart_lines(KILLS, lines)
    assert got[0] is lines[0] and got[1] is lines[1] and got[2] is None
    # one line, two kills of the same actor: only the first kill gets it
    assert match_restart_lines(KILLS[:2], lines[:1]) == [lines[0], None]


def _summary(**changes) -> dict:
    s = {"timed_out": False, "interrupted": False, "exit_code": 0, "kills_done": 2, "kills_planned": 2,
         "done": {"steps": 5000, "episodes": 25, "updates": 300, "seconds": 180.0, "dropped": {}},
         "updates": update_accounting({"steps": 5000, "episodes": 25, "updates": 300,
                                       "contributions": {"0": 150, "1": 150}}, "a3c",
                                      {"steps": 5000, "updates": 300, "dropped": {}}),
         "kills": [{"name": "dtlc-actor-1", "pid": 12, "t": 60.0, "back_pid": 13, "logged_after_s": 1.0},
                   {"name": "dtlc-actor-0", "pid": 11, "t": 120.0, "back_pid": 15, "logged_after_s": 1.0}],
         "restarts_logged": 2, "other_restarts": [], "left_down": [], "orphans": [], "memory": {"checks": {}}}
    s.update(changes)
    return s


def test_verdict_passes_a_clean_soak():
    assert verdict(_summary()) == ([], [])


def test_verdict_fails_on_exit_code_lost_update_and_missing_comeback():
    assert verdict(_summary(exit_code=1))[0] == ["train.py exited with code 1"]
    bad = update_accounting({"steps": 5000, "episodes": 25, "updates": 300, "contributions": {"0": 150, "1": 152}},
                            "a3c", {"steps": 5000, "updates": 300, "dropped": {}})
    assert verdict(_summary(updates=bad))[0] == ["2 applied updates not accounted for (sum(contributions) - updates)"]
    kills = _summary()["kills"]
    kills[1] = {**kills[1], "back_pid": None}
    fails, _ = verdict(_summary(kills=kills))
    assert len(fails) == 1 and "dtlc-actor-0" in fails[0] and "never came back" in fails[0]
    assert "no final 'done' event" in verdict(_summary(done=None))[0][0]
    gaps = update_accounting({"steps": 5000, "episodes": 25, "updates": 300, "contributions": {"0": 150, "1": 150},
                              "seq_gaps": 3}, "a3c", {"steps": 5000, "updates": 300, "dropped": {}})
    assert gaps["seq_gaps"] == 3
    assert verdict(_summary(updates=gaps))[0] == ["3 messages from live actors never reached the learner "
                                                  "(gaps in their sequence numbers)"]


def test_verdict_warns_on_memory_and_foreign_restarts():
    mem = {"checks": {"learner": {"ok": False, "growth": 100 * MIB, "limit": 64 * MIB}}}
    other = [{"t": 30.0, "name": "dtlc-evaluator", "why": "exited with code -6"}]
    fails, warns = verdict(_summary(memory=mem, restarts_logged=3, other_restarts=other))
    assert fails == [] and len(warns) == 2
    assert "dtlc-evaluator at 30 s (exited with code -6)" in warns[0] and "grew by 100 MiB" in warns[1]


def test_kill_schedule():
    s = kill_schedule(60, 180, 1800, 120, seed=0)
    assert s == kill_schedule(60, 180, 1800, 120, seed=0) != kill_schedule(60, 180, 1800, 120, seed=1)
    gaps = [b - a for a, b in zip([0.0, *s], s)]
    assert all(60 - 1e-3 <= g <= 180 + 1e-3 for g in gaps)
    assert s[-1] <= 1680  # nothing in the last 120 s
    assert 1680 / 180 <= len(s) <= 1680 / 60
    assert kill_schedule(60, 180, 100, 120, seed=0) == []


def test_restarts_needed():
    assert restarts_needed(60, 1800, 120, 600) == 13  # 600 // 60 + 1, + 2 margin
    assert restarts_needed(40, 180, 40, 600) == 6  # the run only kills for 140 s: 140 // 40 + 1 + 2


def test_parse_range():
    assert parse_range("60:180") == (60.0, 180.0) and parse_range("90") == (90.0, 90.0)
    for bad in ("60-180", "a:b", "0:10", "30:10", "nan:1"):
        with pytest.raises(SoakError):
            parse_range(bad)


def test_proc_parsing_and_tree():
    p = parse_stat(42, "42 (dtlc-a) (b)) S 7 42 42 0 -1 4194560")
    assert p == ProcInfo(42, 7, "dtlc-a) (b)", "S")
    table = {1: ProcInfo(1, 0, "init", "S"), 7: ProcInfo(7, 1, "dtlc-learner", "S"),
             8: ProcInfo(8, 7, "dtlc-actor-0", "R"), 9: ProcInfo(9, 7, "dtlc-actor-1", "Z"),
             10: ProcInfo(10, 8, "python", "S"), 11: ProcInfo(11, 1, "dtlc-actor-0", "R")}  # 11: another run's
    assert [p.pid for p in descendants(table, 7)] == [7, 8, 9, 10]
    victims = [p.pid for p in descendants(table, 7) if killable(p, include_evaluator=False)]
    assert victims == [8]  # never the learner, never a zombie, never an unnamed child
    assert role_of("python", "python -c from multiprocessing.spawn import spawn_main; spawn_main(tracker_fd=5)") == "starting"
    assert role_of("python", "python -c from multiprocessing.resource_tracker import main;main(8)") == "other"
    assert role_of("dtlc-evaluator") == "evaluator" and role_of("dtlc-actor-12") == "actors"


def test_render_md_reports_the_books():
    s = _summary()
    s.update(algo="a3c", minutes=3.1, came_back=2, restart_lines=[], rollout_steps=16,
             throughput={"window_s": 60.0, "mean_ratio_after_before": 0.9, "overall": 25.0},
             memory=memory_summary(SAMPLES, 60.0, 0, 64 * MIB))
    for k in s["kills"]:
        k.update(n=1, rss=400 * MIB, back_after_s=4.0, overlaps_other_kill=False,
                 throughput={"before": 20.0, "after": 18.0, "ratio": 0.9, "before_s": 60.0, "after_s": 45.0})
    s["failures"], s["warnings"] = verdict(s)
    md = render_md({"command": ["python", "launch/train.py"], "settings": {"kill_every": "60:180"}}, s)
    assert "**Verdict: PASS**" in md
    assert "| lost = contributions - updates | 0 " in md and "| sum of contributions | 300 " in md
    assert "| learner | 500 | 600 | 650 | 640 |" in md
    assert "| 20.0 | 18.0 (45 s) | 0.90 |" in md  # a clipped window shows its length
    assert not math.isnan(s["throughput"]["mean_ratio_after_before"])
