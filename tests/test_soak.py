"""dist_tlc.tools.soak's pure parts on hand-made samples (no SUMO, no training, no torch); every
expected number is worked out by hand in the comment next to it."""
from __future__ import annotations

import math

import pytest

from dist_tlc.tools.soak import (MIB, ProcInfo, SoakError, clock_lag, descendants, kill_schedule, killable,
                                 learner_kill_costs, match_comebacks, match_restart_lines, memory_summary,
                                 parse_minutes, parse_range, parse_stat, rate_between, rate_series, render_md, restarts_needed,
                                 role_of, role_totals, run_events, segment_times, throughput_around,
                                 update_accounting, verdict)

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
    assert verdict(_summary(exit_code=1))[0] == ["train exited with code 1"]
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
    assert role_of("dtlc-starting") == "starting" and role_of("dtlc-forkserver") == "other"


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


# ---- learner kills (issue 15): SIGKILL the learner, resume from its checkpoint
# Segment 0: rows every 10 s from time_s 10 to 60 (20 decisions/s, 1 update per 10 decisions), the
# file written 2 s after each row's time_s (lag 2). The learner is killed at soak time 65; the
# checkpoint it resumes from has 800 decisions / 80 updates (time_s 40). Segment 1 starts at soak
# time 70 and counts time_s on from 40: rows at time_s 50, 60, 70, ... written at soak time
# 50 + 35 = 85, ... (lag 35), 20 decisions/s again from the checkpoint's 800.
SEG0 = [{"time_s": float(t), "train/steps": 20.0 * t, "train/updates": 2.0 * t, "train/replay_size": 20.0 * t}
        for t in range(10, 70, 10)]
SEG1 = [{"time_s": float(t), "train/steps": 800 + 20.0 * (t - 40), "train/updates": 80 + 2.0 * (t - 40),
         "train/replay_size": 20.0 * (t - 40)} for t in range(50, 130, 10)]
OBS = [(r["time_s"] + 2.0, r["time_s"], 0) for r in SEG0] + [(r["time_s"] + 35.0, r["time_s"], 1) for r in SEG1]


def test_segment_times_give_each_segment_its_own_lag():
    times = segment_times(SEG0 + SEG1, [0, len(SEG0)], OBS)
    assert times[:6] == [12.0, 22.0, 32.0, 42.0, 52.0, 62.0]
    assert times[6:9] == [85.0, 95.0, 105.0]  # time_s 50, 60, 70 + lag 35, after the kill at 65
    # old soak.json files: 2-tuples, one segment
    assert segment_times(SEG0, [0], [(o[0], o[1]) for o in OBS[:6]]) == times[:6]
    # a segment with no observation yet borrows the previous lag (a wrong but finite guess, not a crash)
    assert segment_times(SEG0 + SEG1, [0, len(SEG0)], OBS[:6])[6] == 52.0


def test_learner_kill_costs():
    rows = SEG0 + SEG1
    times = segment_times(rows, [0, len(SEG0)], OBS)
    resume = {"t": 70.0, "checkpoint": "ckpt_000000080.pt", "steps": 800, "updates": 80}
    k = learner_kill_costs({"t": 65.0, "pid": 7, "rss": 300 * MIB, "children_exit_s": 1.5, "orphans": [],
                            "resumed_t": 70.0}, resume, times, rows)
    # last row before the kill: time_s 60 -> 1200 decisions, 120 updates; the checkpoint had 800 / 80
    assert (k["rolled_back_updates"], k["rolled_back_steps"]) == (40, 400)
    assert k["downtime_s"] == 20.0  # first row past the checkpoint's 800 decisions: soak time 85
    assert k["before"] == pytest.approx(20.0)  # [5, 65]: interpolated on segment 0's rows
    # replay had 1200 before the kill; segment 1's replay 20 * (time_s - 40) reaches 1200 at time_s 100
    assert k["replay_before"] == 1200 and k["replay_refill_s"] == pytest.approx(100 + 35 - 65)
    assert k["resumed"] and k["checkpoint"] == "ckpt_000000080.pt"
    never = learner_kill_costs({"t": 65.0, "children_exit_s": 1.0, "orphans": []}, None, times[:6], SEG0)
    assert not never["resumed"] and never["downtime_s"] is None and "rolled_back_updates" not in never


def test_rate_series_skips_the_rollback_across_a_resume():
    rows = SEG0 + SEG1
    times = segment_times(rows, [0, len(SEG0)], OBS)
    series = rate_series(times, [r["train/steps"] for r in rows])
    assert len(series) == len(rows) - 2  # the pair across the kill (1200 -> 1000 decisions) is left out
    assert all(v >= 0 for _, v in series)


def test_verdict_fails_on_a_learner_that_never_resumed_or_left_orphans():
    ok = {"t": 600.0, "resumed": True, "orphans": []}
    assert verdict(_summary(learner_kills=[ok], learner_kills_planned=1)) == ([], [])
    fails, _ = verdict(_summary(learner_kills=[{**ok, "resumed": False}], learner_kills_planned=1))
    assert fails == ["the learner killed at 600 s was never resumed (no resume event after it)"]
    fails, _ = verdict(_summary(learner_kills=[{**ok, "orphans": ["dtlc-actor-1 (pid 9)"]}]))
    assert len(fails) == 1 and "dtlc-actor-1 (pid 9)" in fails[0]
    _, warns = verdict(_summary(learner_kills=[], learner_kills_planned=2))
    assert warns == ["2 planned learner kill(s) not done"]


def test_render_md_reports_learner_kills():
    s = _summary()
    s.update(algo="apex", minutes=30.0, came_back=2, restart_lines=[], rollout_steps=None,
             throughput={"window_s": 60.0, "mean_ratio_after_before": 1.0, "overall": 300.0},
             memory=memory_summary(SAMPLES, 60.0, 0, 64 * MIB))
    for k in s["kills"]:
        k.update(n=1, rss=400 * MIB, back_after_s=4.0, overlaps_other_kill=False,
                 throughput={"before": 20.0, "after": 18.0, "ratio": 0.9, "before_s": 60.0, "after_s": 60.0})
    s["learner_kills"] = [{"t": 600.0, "rss": 900 * MIB, "children_exit_s": 1.5, "orphans": [], "resumed": True,
                           "checkpoint": "ckpt_000004000.pt", "downtime_s": 41.0, "rolled_back_updates": 35,
                           "rolled_back_steps": 700, "replay_before": 100000, "replay_refill_s": 380.0,
                           "before": 310.0, "after": 295.5}]
    s["failures"], s["warnings"] = verdict(s)
    md = render_md({"command": ["python", "launch/train.py"], "settings": {"kill_every": "60:180"},
                    "learner_kills": [{}], "resume_command": ["python", "launch/train.py", "--resume", "R"]}, s)
    assert "the learner 1 time(s)" in md.splitlines()[0]
    assert "`python launch/train.py --resume R`" in md
    assert ("| 1 | 10.00 | 900 | 1.5 | none | ckpt_000004000.pt | 41 | 35 / 700 | 100000 / 380 | "
            "310.0 / 295.5 |") in md


def test_parse_learner_minutes():
    assert parse_minutes("20, 10", 1680.0) == [600.0, 1200.0] and parse_minutes("", 1680.0) == []
    for bad in ("x", "0", "29"):  # 29 min is in the quiet tail of a 30-minute soak
        with pytest.raises(SoakError):
            parse_minutes(bad, 1680.0)


def test_analyze_keeps_actor_kill_windows_inside_their_segment(tmp_path):
    """20 s windows. An actor killed 15 s after a learner kill (10 s after the resume at soak time
    70; the next segment's first row is at 85) has no 'before' window of its own: it must not be
    read across the learner's downtime (which once gave after/before = 18) nor enter the mean."""
    import csv
    import json

    from dist_tlc.tools.soak import analyze
    rows = SEG0 + SEG1
    with open(tmp_path / "metrics.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    wall0 = 1_000_000.0
    (tmp_path / "events.jsonl").write_text(json.dumps({"event": "resume", "wall": wall0 + 70.0, "checkpoint": "c.pt",
                                                       "steps": 800, "updates": 80}) + "\n")
    raw = {"settings": {"warmup_s": 10.0, "mem_tolerance_mib": 64.0, "window_s": 60.0}, "wall0": wall0,
           "segments": [{"t": 0.0, "metrics_rows": 0}, {"t": 70.0, "metrics_rows": len(SEG0)}], "clock_obs": OBS,
           "kills": [{"n": 1, "t": 30.0, "name": "dtlc-actor-0", "pid": 11},
                     {"n": 2, "t": 80.0, "name": "dtlc-actor-1", "pid": 12}],
           "sightings": [], "samples": [], "schedule": [30.0, 80.0], "learner_schedule": [65.0],
           "learner_kills": [{"t": 65.0, "pid": 7, "children_exit_s": 1.0, "orphans": [], "resumed_t": 70.0}],
           "exit_code": 0, "timed_out": False, "interrupted": False, "wall_s": 200.0}
    s = analyze(raw, tmp_path, window_s=20.0)
    first, second = s["kills"]
    assert not first["overlaps_learner_kill"] and second["overlaps_learner_kill"]
    assert second["throughput"]["before"] is None  # segment 1's rows start at 85: none before the kill
    assert first["throughput"]["before"] == pytest.approx(20.0) and first["throughput"]["after"] == pytest.approx(20.0)
    assert s["throughput"]["mean_ratio_after_before"] == pytest.approx(first["throughput"]["ratio"])
    assert s["learner_kills"][0]["rolled_back_updates"] == 40 and s["segments"] == 2


def test_rolled_back_is_zero_when_the_checkpoint_is_newer_than_the_last_row():
    rows = SEG0 + SEG1
    times = segment_times(rows, [0, len(SEG0)], OBS)
    newer = {"t": 70.0, "checkpoint": "c.pt", "steps": 1300, "updates": 130}  # last row: 1200 / 120
    k = learner_kill_costs({"t": 65.0, "children_exit_s": 1.0, "orphans": []}, newer, times, rows)
    assert (k["rolled_back_updates"], k["rolled_back_steps"]) == (0, 0)


def test_a_restart_line_long_after_a_kill_is_not_its_own():
    kills = [{"name": "dtlc-actor-0", "t": 600.0}, {"name": "dtlc-actor-0", "t": 1300.0}]
    restarts = [{"name": "dtlc-actor-0", "t": 1301.0}]  # the first victim died with its learner
    assert match_restart_lines(kills, restarts) == [None, restarts[0]]
