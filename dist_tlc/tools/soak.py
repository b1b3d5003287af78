"""Soak benchmark: one long training run with actors SIGKILLed at random times (issue 6, item 7),
and the learner itself SIGKILLed at set times and resumed from its last checkpoint (issue 15).

    raw = Soak(cmd, run_dir, out, schedule, seed=0).run()   # sample, kill, wait for train
    summary = analyze(raw, run_dir)                         # restarts, updates, memory, throughput
    write_outputs(raw, summary, out)                        # soak.json, soak.md, soak.png
    rc = run(args, plan(args), report_dir)                  # dist-tlc soak: all of it, from its options

What is measured, and why:
- Restarts. The learner's supervisor (dist_tlc/wiring.py) restarts a dead actor under the same
  id. From outside, "came back" means the victim's process name (dtlc-actor-N) appears again on
  a new pid among the learner's children; the run's "restart" events (events.jsonl) are counted
  separately, so a restart that was recorded but never came up shows as a difference.
- Updates lost. A3C applies every accepted gradient with exactly one optimizer step, and the
  learner counts it once per actor in counters["contributions"]; so in the final checkpoint
  sum(contributions) - updates must be 0: a kill may cost the victim's partial rollout, never a
  half-applied or double-counted gradient. Dropped gradients (stale, duplicate, ...) were never
  applied; they are reported by reason from the run's final "done" event. For Ape-X updates are
  learner SGD steps, so only contributions (transition batches) and transitions are reported.
- Memory. RSS of every process over time, by role. After a warm-up the learner may grow by at
  most its replay's size (Ape-X; zero for A3C) plus a tolerance, and no actor process (old or
  restarted) may grow beyond the largest actor RSS at the end of the warm-up plus the tolerance.
  The memory verdict is reported, not part of the exit code (RSS depends on the allocator).
- Throughput. Decisions/s from metrics.csv's cumulative train/steps, interpolated, over the 60 s
  before and after each kill; the "after" window includes the restart, which is the point.
- Learner kills (`learner_kills`, soak times). SIGKILL to the learner process alone (train:
  a crash, no final checkpoint). Its actors and evaluators must notice (they poll their parent)
  and exit on their own; one still alive after `orphan_wait_s` is a failure (it is SIGKILLed).
  Then `resume_cmd` (train --resume RUN_DIR) starts the next segment. A kill waits until the
  running segment has written a checkpoint (without one a resume has nothing to start from). What a learner kill
  costs by design is what was done since the last checkpoint: "rolled back" = the updates and
  decisions of the last metrics.csv row before the kill less those of the checkpoint the resume
  event names (a lower bound: the row is up to log_every_seconds old). Under Ape-X without
  apex.save_replay the replay starts empty again; its refill time is reported. The books check
  above then runs on the final checkpoint of the last segment, which carries the counters on.
  metrics.csv rows are split into segments at the row count seen when each segment started
  (time_s restarts from the checkpoint's), and each segment gets its own clock lag.

metrics.csv times are seconds since the learner started; they are put on the soak's clock with
the file's modification time at the moment a new row appeared (the row was written then).

Processes are looked for only among the descendants of the train this soak started, never by
name machine-wide: another run with the same process names may be on the machine.
"""
from __future__ import annotations

import json
import math
import os
import random
import signal
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from ..atomic import write_json
from ..config import load_config, parse_overrides
from ..events import ACTOR_PROCESS_PREFIX as ACTOR_PREFIX
from ..events import EVALUATOR_PROCESS_PREFIX  # every evaluator: dtlc-evaluator, dtlc-eval-1, ...
from ..events import LEARNER_PROCESS as LEARNER_NAME
from ..events import read_events
from ..host import PACKAGE_ROOT, proc_status_bytes, read_csv
from ..procs import STARTING_NAME

ROLES = ("learner", "actors", "evaluator", "starting", "other")
MIB = 2**20
FORMAT = "dist_tlc-soak-1"


class SoakError(ValueError):
    """Bad soak input (a range, a config, a run directory); the message says which and why."""


# ----------------------------------------------------------------- input
def parse_range(text: str) -> tuple[float, float]:
    """'60:180' -> (60.0, 180.0): seconds between kills, drawn uniformly in [lo, hi]."""
    lo_s, sep, hi_s = text.partition(":")
    try:
        lo, hi = float(lo_s), float(hi_s if sep else lo_s)
    except ValueError:
        raise SoakError(f"--kill-every {text!r}: expected LO:HI in seconds, e.g. 60:180") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= 0 or hi < lo:
        raise SoakError(f"--kill-every {text!r}: need 0 < LO <= HI")
    return lo, hi


def kill_schedule(lo: float, hi: float, duration_s: float, quiet_tail_s: float, seed: int) -> list[float]:
    """Kill times (s after the start): gaps uniform in [lo, hi], none in the last `quiet_tail_s`
    (so the run ends cleanly and the last victim has time to come back)."""
    rng = random.Random(seed)
    out: list[float] = []
    t = 0.0
    while True:
        t += rng.uniform(lo, hi)
        if t > duration_s - quiet_tail_s:
            return out
        out.append(round(t, 3))


def parse_minutes(text: str, last_s: float) -> list[float]:
    """'10,20' -> [600.0, 1200.0] (soak seconds); each must fall after 0 and before the quiet tail."""
    out = []
    for part in filter(None, (x.strip() for x in text.split(","))):
        try:
            v = 60.0 * float(part)
        except ValueError:
            raise SoakError(f"--kill-learner-at {text!r}: expected minutes, e.g. 10,20") from None
        if not 0 < v <= last_s:
            raise SoakError(f"--kill-learner-at {part}: must be after 0 and at most {last_s / 60:g} min "
                            "(the run's minutes less --quiet-tail)")
        out.append(v)
    return sorted(out)


def restarts_needed(lo: float, duration_s: float, quiet_tail_s: float, window_s: float) -> int:
    """A transport.max_restarts that the schedule cannot exhaust. Kills are >= lo apart, so one
    actor takes at most floor(span / lo) + 1 of them in any window (span: the restart window or
    the killing part of the run, whichever is shorter); the supervisor leaves an actor down when
    `max_restarts` earlier restarts are in the window. +1 for a detection delay that makes two
    restarts slightly closer than their kills, +1 for a restart that was not ours (silence)."""
    span = max(0.0, min(window_s, duration_s - quiet_tail_s))
    return int(span // lo) + 1 + 2


# ----------------------------------------------------------------- processes (/proc)
@dataclass(frozen=True)
class ProcInfo:
    pid: int
    ppid: int
    name: str  # Linux comm (15 bytes): what host.name_process wrote
    state: str  # R, S, D, Z (zombie: dead, not yet reaped by its parent), ...


def parse_stat(pid: int, text: str) -> ProcInfo:
    """One /proc/PID/stat line. comm is between the first '(' and the last ')' (it may hold both)."""
    left, right = text.index("("), text.rindex(")")
    rest = text[right + 2:].split()
    return ProcInfo(pid, int(rest[1]), text[left + 1:right], rest[0])


def process_table(proc: str = "/proc") -> dict[int, ProcInfo]:
    """Every process now; ones that exit while being read are skipped."""
    out: dict[int, ProcInfo] = {}
    for entry in os.listdir(proc):
        if not entry.isdigit():
            continue
        try:
            with open(f"{proc}/{entry}/stat") as f:
                out[int(entry)] = parse_stat(int(entry), f.read())
        except (OSError, ValueError, IndexError):
            continue
    return out


def descendants(table: dict[int, ProcInfo], root: int) -> list[ProcInfo]:
    """`root` and everything below it (by ppid), root first."""
    children: dict[int, list[ProcInfo]] = {}
    for p in table.values():
        children.setdefault(p.ppid, []).append(p)
    out = [table[root]] if root in table else []
    todo = [root]
    while todo:
        for c in sorted(children.get(todo.pop(), []), key=lambda p: p.pid):
            out.append(c)
            todo.append(c.pid)
    return out


def rss_of(pid: int, proc: str = "/proc") -> int | None:
    """VmRSS in bytes; None when the process is gone or a zombie (no memory left to count)."""
    return proc_status_bytes("VmRSS", pid, proc)


def role_of(name: str, cmdline: str = "") -> str:
    """learner / actors / evaluator by process name; a child that has not named itself yet is
    "starting" (a replacement that has not reached actor_main: its memory belongs to the restart),
    forked (dist_tlc.procs.STARTING_NAME) or spawned (its command line); else "other"
    (multiprocessing's fork server and resource tracker)."""
    if name == LEARNER_NAME:
        return "learner"
    if name.startswith(ACTOR_PREFIX):
        return "actors"
    if name.startswith(EVALUATOR_PROCESS_PREFIX):
        return "evaluator"
    if name == STARTING_NAME:  # forked from the fork server, before it names itself (dist_tlc.procs)
        return "starting"
    return "starting" if "spawn_main" in cmdline else "other"


def cmdline_of(pid: int, proc: str = "/proc") -> str:
    try:
        with open(f"{proc}/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def killable(p: ProcInfo, include_evaluator: bool) -> bool:
    evaluator = include_evaluator and p.name.startswith(EVALUATOR_PROCESS_PREFIX)
    return p.state != "Z" and (p.name.startswith(ACTOR_PREFIX) or evaluator)


# ----------------------------------------------------------------- files of the run
def read_metrics(path: Path, skip: Sequence[str] = ()) -> list[dict[str, float]]:
    """metrics.csv as numbers (empty cells and the `skip` columns left out); [] when the file is not there yet."""
    out = []
    for r in read_csv(path):
        try:
            out.append({k: float(v) for k, v in r.items() if k and k not in skip and v not in ("", None)})
        except ValueError:  # a row being written as we read
            continue
    return [r for r in out if "time_s" in r and "train/steps" in r]


def metrics_as_written(run_dir: Path, resumes: Sequence[dict[str, Any]]) -> tuple[list[dict[str, float]], list[int]]:
    """metrics.csv as the learners wrote it. A resumed learner moves the rows written after its
    checkpoint to metrics.rolled_back.csv (rundir.RunDir.roll_back_tables), each with the row it
    was; they are put back there, the last resume's first. Returns the rows and, per resume event
    (oldest first), how many rows it moved, which shifts the row counts the soak saw at later
    segment starts."""
    from ..rundir import ROLLED_BACK
    rows = read_metrics(run_dir / "metrics.csv")
    moved = [int((r.get("rolled_back") or {}).get("metrics", 0)) for r in resumes]
    side = read_metrics(run_dir / f"metrics.{ROLLED_BACK}.csv", skip=("rolled_back_at", "resumed_from"))
    groups, at = [], 0
    for n in moved:
        groups.append(side[at:at + n])
        at += n
    for group in reversed(groups):
        if group:
            first = int(group[0]["row"]) - 1
            rows[first:first] = [{k: v for k, v in r.items() if k != "row"} for r in group]
    return rows, moved


def run_events(events: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Restarts, processes left down, and the final "done" of a run, from its events (events.py).
    Times ("wall") are Unix seconds."""
    def entry(e: dict[str, Any]) -> dict[str, Any]:
        return {"wall": float(e["wall"]), "name": e.get("process", "?"), "why": e.get("why", ""),
                "exit_code": e.get("exit_code")}
    done = next((e for e in reversed(events) if e.get("event") == "done"), None)
    return {"restarts": [entry(e) for e in events if e.get("event") == "restart"],
            "resumes": [{"wall": float(e["wall"]), "checkpoint": e.get("checkpoint"), "steps": int(e["steps"]),
                         "updates": int(e["updates"]), "rolled_back": e.get("rolled_back") or {}}
                        for e in events if e.get("event") == "resume"],
            "left_down": [entry(e) for e in events if e.get("event") == "gave_up"],
            "done": None if done is None else {
                "steps": int(done["steps"]), "episodes": int(done["episodes"]), "updates": int(done["updates"]),
                "seconds": float(done["seconds"]), "dropped": {str(k): int(v) for k, v in done["dropped"].items()},
                "seq_gaps": int(done["seq_gaps"]) if done.get("seq_gaps") is not None else None}}


# ----------------------------------------------------------------- analysis (pure)
def clock_lag(observations: Sequence[tuple[float, float]]) -> float | None:
    """Seconds to add to a metrics.csv time_s to get soak time, from (soak time the file was
    last written, time_s of its last row) pairs; the median, so one odd stat does not matter."""
    if not observations:
        return None
    return float(statistics.median(t - ts for t, ts in observations))


def segment_times(rows: Sequence[dict[str, float]], starts: Sequence[int],
                  clock_obs: Sequence[Sequence[float]]) -> list[float]:
    """Soak time of every metrics.csv row. Rows from index starts[k] on belong to segment k (one
    train process; a resumed learner counts time_s on from its checkpoint, so each segment has
    its own lag). An observation is (soak time the file was written, time_s of its last row[,
    segment]); a segment without observations uses the previous segment's lag (else 0)."""
    bounds = list(starts) or [0]
    lags: list[float] = []
    for k in range(len(bounds)):
        obs = [(o[0], o[1]) for o in clock_obs if (o[2] if len(o) > 2 else 0) == k]
        lag = clock_lag(obs)
        lags.append(lag if lag is not None else (lags[-1] if lags else 0.0))
    out = []
    for i, r in enumerate(rows):
        k = max(j for j, b in enumerate(bounds) if b <= i) if i >= bounds[0] else 0
        out.append(r["time_s"] + lags[k])
    return out


def learner_kill_costs(kill: dict[str, Any], resume: dict[str, Any] | None, times: Sequence[float],
                       rows: Sequence[dict[str, float]], window_s: float = 60.0) -> dict[str, Any]:
    """What one learner kill cost: the work rolled back to the checkpoint the resume started from
    (last row before the kill less the checkpoint's counters: a lower bound), the time until the
    resumed learner wrote a row with more decisions than its checkpoint (downtime), the replay's
    refill (Ape-X), and decisions/s before the kill and after the downtime."""
    before = [i for i, t in enumerate(times) if t <= kill["t"]]
    after = [i for i, t in enumerate(times) if t > kill["t"]]
    last = rows[before[-1]] if before else None
    out: dict[str, Any] = {"t": kill["t"], "pid": kill.get("pid"), "rss": kill.get("rss"),
                           "children_exit_s": kill.get("children_exit_s"), "orphans": kill.get("orphans", []),
                           "resumed_at": kill.get("resumed_t"), "resumed": resume is not None,
                           "checkpoint": resume.get("checkpoint") if resume else None}
    if last is not None and resume is not None:  # a checkpoint newer than the last row: 0 (a row is
        # written every log_every_seconds, a checkpoint every checkpoint_every updates)
        out["rolled_back_updates"] = max(0, int(last.get("train/updates", 0)) - resume["updates"])
        out["rolled_back_steps"] = max(0, int(last["train/steps"]) - resume["steps"])
    steps = [r["train/steps"] for r in rows]
    first = next((i for i in after if resume is None or rows[i]["train/steps"] > resume["steps"]), None)
    out["downtime_s"] = round(times[first] - kill["t"], 1) if first is not None else None
    n = len(before)  # rows after the kill belong to the next segment: not interpolated into "before"
    out["before"] = rate_between(times[:n], steps[:n], kill["t"] - window_s, kill["t"])[0]
    out["after"] = (rate_between(times, steps, times[first], times[first] + window_s)[0]
                    if first is not None else None)
    size = last.get("train/replay_size") if last is not None else None
    if size is not None:
        out["replay_before"] = int(size)
        refill = next((i for i in after if rows[i].get("train/replay_size", 0) >= size), None)
        out["replay_refill_s"] = round(times[refill] - kill["t"], 1) if refill is not None else None
    return out


def rate_between(times: Sequence[float], counts: Sequence[float], a: float, b: float,
                 min_fraction: float = 0.5) -> tuple[float | None, float]:
    """(count per second over [a, b], seconds actually covered) with the cumulative count linearly
    interpolated between rows; the window is clipped to the rows, and None when less than
    `min_fraction` of it is covered."""
    if len(times) < 2 or b <= a:
        return None, 0.0
    lo, hi = max(a, times[0]), min(b, times[-1])
    if hi - lo < min_fraction * (b - a):
        return None, max(0.0, hi - lo)
    return (_interp(hi, times, counts) - _interp(lo, times, counts)) / (hi - lo), hi - lo


def _interp(x: float, xs: Sequence[float], ys: Sequence[float]) -> float:
    for i in range(1, len(xs)):
        if x <= xs[i]:
            x0, x1 = xs[i - 1], xs[i]
            f = 0.0 if x1 == x0 else (x - x0) / (x1 - x0)
            return ys[i - 1] + f * (ys[i] - ys[i - 1])
    return ys[-1]


def throughput_around(times: Sequence[float], steps: Sequence[float], t: float,
                      window_s: float = 60.0) -> dict[str, Any]:
    """Decisions/s in the `window_s` before and after time t, and after / before."""
    before, cov_b = rate_between(times, steps, t - window_s, t)
    after, cov_a = rate_between(times, steps, t, t + window_s)
    ratio = after / before if before and after is not None else None
    return {"before": before, "after": after, "ratio": ratio, "before_s": cov_b, "after_s": cov_a}


def rate_series(times: Sequence[float], counts: Sequence[float]) -> list[tuple[float, float]]:
    """(midpoint time, rate) between consecutive rows, for a plot; none across a learner kill (the
    resumed learner's count starts again from its checkpoint's, lower than the last row's)."""
    return [((times[i - 1] + times[i]) / 2, (counts[i] - counts[i - 1]) / (times[i] - times[i - 1]))
            for i in range(1, len(times)) if times[i] > times[i - 1] and counts[i] >= counts[i - 1]]


def role_totals(sample: dict[str, Any]) -> dict[str, int]:
    """RSS bytes of one sample summed per role (a role with no process is absent)."""
    out: dict[str, int] = {}
    for p in sample["procs"]:
        if p.get("rss") is not None:
            out[p["role"]] = out.get(p["role"], 0) + int(p["rss"])
    return out


def memory_summary(samples: Sequence[dict[str, Any]], warmup_s: float, allowance_bytes: int,
                   tolerance_bytes: int) -> dict[str, Any]:
    """RSS per role at start / after warm-up / max / end, and the growth checks (see module doc).
    `allowance_bytes`: how much the learner may legitimately grow after the warm-up (the replay)."""
    out: dict[str, Any] = {"roles": {}, "warmup_s": warmup_s, "allowance_bytes": allowance_bytes,
                           "tolerance_bytes": tolerance_bytes}
    if not samples:
        out["checks"] = {}
        return out
    totals = [(s["t"], role_totals(s)) for s in samples]
    warm_i = next((i for i, (t, _) in enumerate(totals) if t >= warmup_s), len(totals) - 1)
    for role in ROLES:
        present = [(t, v[role]) for t, v in totals if role in v]
        if not present:
            continue
        warm = next((v for t, v in present if t >= warmup_s), present[-1][1])
        out["roles"][role] = {"start": present[0][1], "warm": warm, "max": max(v for _, v in present),
                              "end": present[-1][1]}
    learner = [(t, v["learner"]) for t, v in totals[warm_i:] if "learner" in v]
    checks: dict[str, Any] = {}
    if learner:
        growth = max(v for _, v in learner) - learner[0][1]
        checks["learner"] = {"warm": learner[0][1], "max_after_warmup": max(v for _, v in learner),
                             "growth": growth, "limit": allowance_bytes + tolerance_bytes,
                             "slope_mib_per_hour": _slope(learner) * 3600 / MIB,
                             "ok": growth <= allowance_bytes + tolerance_bytes}
    per_actor = [(s["t"], max((int(p["rss"]) for p in s["procs"] if p["role"] == "actors" and p.get("rss")),
                              default=None)) for s in samples]
    per_actor_after = [(t, v) for t, v in per_actor[warm_i:] if v is not None]
    if per_actor_after:
        warm_v = per_actor_after[0][1]
        top = max(v for _, v in per_actor_after)
        checks["actor"] = {"warm": warm_v, "max_after_warmup": top, "growth": top - warm_v,
                           "limit": tolerance_bytes, "ok": top - warm_v <= tolerance_bytes}
    out["checks"] = checks
    return out


def _slope(points: Sequence[tuple[float, float]]) -> float:
    """Least-squares slope (units per second); 0 for fewer than two distinct times."""
    n = len(points)
    if n < 2:
        return 0.0
    mt = sum(t for t, _ in points) / n
    mv = sum(v for _, v in points) / n
    den = sum((t - mt) ** 2 for t, _ in points)
    return 0.0 if den == 0 else sum((t - mt) * (v - mv) for t, v in points) / den


def match_comebacks(kills: Sequence[dict[str, Any]], sightings: Sequence[dict[str, Any]]) -> list[dict[str, Any] | None]:
    """For each kill, the first sighting after it of the victim's name on another pid (the
    supervisor's replacement), or None if it never came back."""
    out: list[dict[str, Any] | None] = []
    for k in kills:
        out.append(next((s for s in sightings if s["name"] == k["name"] and s["pid"] != k["pid"]
                         and s["t"] >= k["t"]), None))
    return out


def match_restart_lines(kills: Sequence[dict[str, Any]], restarts: Sequence[dict[str, Any]],
                        slack_s: float = 1.0, within_s: float = 120.0) -> list[dict[str, Any] | None]:
    """For each kill, the first not-yet-used log restart of the same name at or after it (log
    times are whole seconds: `slack_s` of rounding) and at most `within_s` after it. A victim
    whose learner was killed before it could be restarted comes back as a fresh actor of the
    resumed learner, with no restart event; without the bound it would take a later kill's."""
    used: set[int] = set()
    out: list[dict[str, Any] | None] = []
    for k in kills:
        hit = None
        for i, r in enumerate(restarts):
            if i not in used and r["name"] == k["name"] and k["t"] - slack_s <= r["t"] <= k["t"] + within_s:
                hit = i
                break
        if hit is not None:
            used.add(hit)
        out.append(restarts[hit] if hit is not None else None)
    return out


def update_accounting(counters: dict[str, Any] | None, algo: str, done: dict[str, Any] | None,
                      inserted: int | None = None) -> dict[str, Any]:
    """Applied vs counted updates in the final checkpoint (module doc: why this is the check)."""
    if counters is None:
        return {"algo": algo, "checkpoint": False, "lost": None, "check": "no final checkpoint"}
    contrib = {str(k): int(v) for k, v in counters.get("contributions", {}).items()}
    applied = sum(contrib.values())
    updates = int(counters["updates"])
    out: dict[str, Any] = {"algo": algo, "checkpoint": True, "updates": updates, "contributions": contrib,
                           "contributions_sum": applied, "steps": int(counters["steps"]),
                           "episodes": int(counters["episodes"]),
                           "dropped": (done or {}).get("dropped"),
                           "dropped_total": sum((done or {}).get("dropped", {}).values()) if done else None,
                           # messages an actor numbered but the learner never saw (lost in transit)
                           "seq_gaps": (int(counters["seq_gaps"]) if "seq_gaps" in counters else None),
                           "final_matches_done": (done is not None and done["updates"] == updates
                                                  and done["steps"] == int(counters["steps"]))}
    from ..algos import get_algo
    if get_algo(algo).message_is_update:
        out.update(lost=applied - updates, check=f"{algo}: sum(contributions) - updates")
    else:
        out.update(lost=None, transitions=inserted,
                   check=f"none for {algo} (updates are learner steps, not actor messages; the lost-update "
                         "check needs one update per message, as A3C has)")
    return out


def analyze(raw: dict[str, Any], run_dir: Path, window_s: float = 60.0, warmup_s: float | None = None,
            tolerance_mib: float | None = None) -> dict[str, Any]:
    """Everything soak.md reports, from the soak's raw record and the run directory."""
    run_dir = Path(run_dir)
    settings = raw["settings"]
    warmup_s = settings["warmup_s"] if warmup_s is None else warmup_s
    tolerance_mib = settings["mem_tolerance_mib"] if tolerance_mib is None else tolerance_mib
    log = run_events(read_events(run_dir))
    for r in (*log["restarts"], *log["left_down"]):
        r["t"] = r["wall"] - raw["wall0"]
    rows, moved = metrics_as_written(run_dir, log["resumes"])
    segments = raw.get("segments") or [{"t": 0.0, "metrics_rows": 0}]
    # segment k started when the file held its rows after the rollbacks of resumes 1 .. k-1
    seg_starts = [g["metrics_rows"] + sum(moved[:max(0, k - 1)]) for k, g in enumerate(segments)]
    times = segment_times(rows, seg_starts, raw["clock_obs"])
    lag = clock_lag([(o[0], o[1]) for o in raw["clock_obs"] if (o[2] if len(o) > 2 else 0) == 0]) or 0.0
    steps = [r["train/steps"] for r in rows]
    resumes = [{**r, "t": r["wall"] - raw["wall0"]} for r in log["resumes"]]
    learner_kills = []
    for k in raw.get("learner_kills", []):
        resume = next((r for r in resumes if r["t"] >= k["t"]), None)
        learner_kills.append(learner_kill_costs(k, resume, times, rows, window_s))
    counters, inserted, algo, allowance, rollout = _final_state(run_dir)
    comeback = match_comebacks(raw["kills"], raw["sightings"])
    logged = match_restart_lines(raw["kills"], log["restarts"])
    kills = []
    starts = seg_starts + [len(rows)]
    for k, back, line in zip(raw["kills"], comeback, logged):
        # the rows of the segment the kill fell in: a window never reaches across a learner kill
        seg = max([i for i, g in enumerate(segments) if g["t"] <= k["t"]], default=0)
        lo, hi = starts[seg], starts[seg + 1]
        tp = throughput_around(times[lo:hi], steps[lo:hi], k["t"], window_s)
        others = [o["t"] for o in raw["kills"] if o is not k and abs(o["t"] - k["t"]) < window_s]
        near_learner = [lk["t"] for lk in raw.get("learner_kills", []) if abs(lk["t"] - k["t"]) < window_s]
        kills.append({**k, "back_pid": back["pid"] if back else None,
                      "back_after_s": round(back["t"] - k["t"], 2) if back else None,
                      "logged_after_s": round(line["t"] - k["t"], 1) if line else None,
                      "logged_why": line["why"] if line else None,
                      "throughput": tp, "overlaps_other_kill": bool(others),
                      "overlaps_learner_kill": bool(near_learner)})
    ours = {id(line) for line in logged if line is not None}
    other_restarts = [{"t": round(r["t"], 1), "name": r["name"], "why": r["why"]}
                      for r in log["restarts"] if id(r) not in ours]
    ratios = [k["throughput"]["ratio"] for k in kills  # a learner kill's downtime is not the actor's
              if k["throughput"]["ratio"] is not None and not k["overlaps_learner_kill"]]
    memory = memory_summary(raw["samples"], warmup_s, allowance, int(tolerance_mib * MIB))
    updates = update_accounting(counters, algo, log["done"], inserted)
    last_t = raw["samples"][-1]["t"] if raw["samples"] else 0.0
    summary = {
        "format": FORMAT, "algo": algo, "exit_code": raw["exit_code"], "timed_out": raw["timed_out"],
        "interrupted": raw["interrupted"], "minutes": round(raw["wall_s"] / 60, 2),
        "sampled_minutes": round(last_t / 60, 2), "clock_lag_s": lag, "kills": kills,
        "kills_planned": len(raw["schedule"]), "kills_done": len(raw["kills"]),
        "restarts_logged": len(log["restarts"]), "restart_lines": log["restarts"], "left_down": log["left_down"],
        "other_restarts": other_restarts,
        "came_back": sum(1 for k in kills if k["back_pid"] is not None),
        "throughput": {"window_s": window_s, "mean_ratio_after_before": statistics.fmean(ratios) if ratios else None,
                       "overall": rate_between(times, steps, times[0], times[-1])[0] if len(times) > 1 else None},
        "memory": memory, "updates": updates, "done": log["done"], "rollout_steps": rollout,
        "learner_kills": learner_kills, "learner_kills_planned": len(raw.get("learner_schedule", [])),
        "segments": len(segments),
        "orphans": raw.get("orphans", []), "metrics_rows": len(rows),
        "series": {"throughput": rate_series(times, steps),
                   "rss": [(s["t"], role_totals(s)) for s in raw["samples"]]},
    }
    summary["failures"], summary["warnings"] = verdict(summary)
    return summary


def _final_state(run_dir: Path) -> tuple[dict | None, int | None, str, int, int | None]:
    """(counters, Ape-X transitions, algo, learner memory allowance, decisions a killed actor may
    lose) from the run's config and newest checkpoint. Imports torch, so only here and not at
    module import."""
    from ..algos import get_algo
    from ..config import load_config
    from ..algos.core import SignalSpecs
    from ..policy import network_spec
    from ..rundir import RunDir, load_checkpoint
    cfg = load_config(run_dir / "config.toml") if (run_dir / "config.toml").exists() else None
    algo = cfg.train.algo if cfg else "a3c"
    allowance = get_algo(algo).learner_memory_bytes(cfg, SignalSpecs(*network_spec(cfg))) if cfg is not None else 0
    state = None
    for path in reversed(RunDir(run_dir, create=False).checkpoints()):  # not load_latest_checkpoint: it logs
        try:
            state = load_checkpoint(path)
            break
        except Exception:  # noqa: BLE001 - truncated or corrupt: the previous one, as a resume would
            continue
    rollout = get_algo(algo).decisions_per_message(cfg) if cfg else None
    if state is None:
        return None, None, algo, allowance, rollout
    inserted = state.get("inserted")
    return state["counters"], int(inserted) if inserted is not None else None, algo, allowance, rollout


def verdict(s: dict[str, Any]) -> tuple[list[str], list[str]]:
    """(failures, warnings). Failures set the exit code: train failed, an applied update is
    lost, a killed actor never came back, or the books cannot be checked at all."""
    fail, warn = [], []
    if s["timed_out"]:
        fail.append("train ran past its time budget and was killed")
    if s["interrupted"]:
        fail.append("the soak was interrupted")
    if s["exit_code"] != 0:
        fail.append(f"train exited with code {s['exit_code']}")
    if s["done"] is None:
        fail.append("no final 'done' event in events.jsonl (the learner did not finish normally)")
    u = s["updates"]
    if not u.get("checkpoint"):
        fail.append("no checkpoint to check the updates against")
    else:
        if u["lost"]:
            fail.append(f"{u['lost']} applied updates not accounted for (sum(contributions) - updates)")
        if u.get("seq_gaps"):
            fail.append(f"{u['seq_gaps']} messages from live actors never reached the learner (gaps in their "
                        "sequence numbers)")
        if s["done"] is not None and not u["final_matches_done"]:
            fail.append("the newest checkpoint is not the final one (its counters differ from the 'done' event)")
    for k in s.get("learner_kills", []):
        if not k["resumed"]:
            fail.append(f"the learner killed at {k['t']:.0f} s was never resumed (no resume event after it)")
        if k["orphans"]:
            fail.append(f"after the learner kill at {k['t']:.0f} s these outlived it and were SIGKILLed: "
                        f"{', '.join(k['orphans'])}")
    if len(s.get("learner_kills", [])) < s.get("learner_kills_planned", 0):
        warn.append(f"{s['learner_kills_planned'] - len(s['learner_kills'])} planned learner kill(s) not done")
    for k in s["kills"]:
        if k["back_pid"] is None:
            fail.append(f"{k['name']} (pid {k['pid']}, killed at {k['t']:.0f} s) never came back")
        elif k["logged_after_s"] is None and not k.get("overlaps_learner_kill"):
            warn.append(f"{k['name']} came back but no restart event for it is in events.jsonl")
    if s["left_down"]:
        warn.append(f"the supervisor left {len(s['left_down'])} process(es) down")
    if s["other_restarts"]:
        warn.append(f"{len(s['other_restarts'])} restart(s) in the log that were not our kills: "
                    + ", ".join(f"{r['name']} at {r['t']:.0f} s ({r['why']})" for r in s["other_restarts"]))
    for name, c in s["memory"].get("checks", {}).items():
        if not c["ok"]:
            warn.append(f"{name} RSS grew by {c['growth'] / MIB:.0f} MiB after the warm-up "
                        f"(limit {c['limit'] / MIB:.0f} MiB)")
    if s["orphans"]:
        warn.append(f"{len(s['orphans'])} process(es) outlived train: {s['orphans']}")
    if s["kills_done"] < s["kills_planned"]:
        warn.append(f"{s['kills_planned'] - s['kills_done']} planned kill(s) not done (no actor alive in time)")
    return fail, warn


# ----------------------------------------------------------------- the run
class Soak:
    """Starts train in its own process group, samples its processes, kills actors on schedule.

    One loop, `tick_s` apart: read the process table (cheap) to see new pids and to kill on time;
    every `sample_s` also RSS and metrics.csv. A killed victim's replacement is usually up within
    seconds, so the tick, not the sample interval, sets how exactly its comeback is timed."""

    def __init__(self, cmd: list[str], run_dir: Path, out: Path, schedule: list[float], seed: int,
                 duration_s: float, quiet_tail_s: float, kill_evaluator: bool = False, sample_s: float = 5.0,
                 tick_s: float = 0.5, grace_s: float = 300.0, settings: dict[str, Any] | None = None,
                 echo: Callable[[str], None] = print, learner_schedule: Sequence[float] = (),
                 resume_cmd: list[str] | None = None, orphan_wait_s: float = 30.0, env: dict[str, str] | None = None):
        if learner_schedule and not resume_cmd:
            raise SoakError("learner kills need the command that resumes the run (resume_cmd)")
        self.cmd, self.run_dir, self.out, self.schedule = cmd, Path(run_dir), Path(out), schedule
        self.learner_schedule, self.resume_cmd, self.orphan_wait_s = sorted(learner_schedule), resume_cmd, orphan_wait_s
        self.rng = random.Random(seed + 1)  # victims: a stream apart from the schedule's
        self.duration_s, self.quiet_tail_s, self.kill_evaluator = duration_s, quiet_tail_s, kill_evaluator
        self.sample_s, self.tick_s, self.grace_s = sample_s, tick_s, grace_s
        self.echo = echo
        self.env = env  # the training run's environment (None: this process's)
        self.raw: dict[str, Any] = {"format": FORMAT, "command": cmd, "cwd": os.getcwd(), "run_dir": str(run_dir),
                                    "seed": seed, "schedule": schedule, "settings": settings or {},
                                    "learner_schedule": sorted(learner_schedule), "resume_command": resume_cmd,
                                    "learner_kills": [], "segments": [],
                                    "kills": [], "sightings": [], "samples": [], "clock_obs": [],
                                    "exit_code": None, "timed_out": False, "interrupted": False, "orphans": []}
        self._seen: set[tuple[str, int]] = set()
        self._metrics_stamp: tuple[float, int] | None = None
        self._last_metrics: dict[str, float] | None = None
        self._awaiting: list[dict[str, Any]] = []  # kills whose victim has not come back yet

    def _say(self, t: float, text: str) -> None:
        self.echo(f"[{t / 60:5.1f} min] {text}")

    # ---- one tick
    def _tree(self, root: int, t: float) -> list[ProcInfo]:
        tree = descendants(process_table(), root)
        for p in tree:
            if p.state != "Z" and p.name.startswith("dtlc-") and (p.name, p.pid) not in self._seen:
                self._seen.add((p.name, p.pid))
                self.raw["sightings"].append({"t": round(t, 2), "name": p.name, "pid": p.pid})
                for k in list(self._awaiting):
                    if k["name"] == p.name and k["pid"] != p.pid:
                        self._awaiting.remove(k)
                        self._say(t, f"  {p.name} back as pid {p.pid}, {t - k['t']:.1f} s after kill #{k['n']}")
        return tree

    def _sample(self, tree: list[ProcInfo], t: float) -> None:
        root = tree[0].pid if tree else -1  # train is the learner, also before it names itself
        procs = [{"pid": p.pid, "name": p.name, "rss": rss_of(p.pid),
                  "role": "learner" if p.pid == root else
                  role_of(p.name, "" if p.name.startswith("dtlc-") else cmdline_of(p.pid))}
                 for p in tree if p.state != "Z"]
        path = self.run_dir / "metrics.csv"
        try:
            st = path.stat()
        except OSError:
            st = None
        if st is not None and (st.st_mtime, st.st_size) != self._metrics_stamp:
            rows = read_metrics(path)
            st2 = path.stat()
            if rows and (st2.st_mtime, st2.st_size) == (st.st_mtime, st.st_size):  # no row added while reading
                self._metrics_stamp = (st.st_mtime, st.st_size)
                self._last_metrics = rows[-1]
                self.raw["clock_obs"].append((round(st.st_mtime - self.raw["wall0"], 4), rows[-1]["time_s"],
                                              len(self.raw["segments"]) - 1))
        m = self._last_metrics
        self.raw["samples"].append({"t": round(t, 2), "procs": procs, "load1": round(os.getloadavg()[0], 2),
                                    "metrics": None if m is None else {
                                        "time_s": m["time_s"], "steps": m["train/steps"],
                                        "updates": m.get("train/updates"), "steps_per_s": m.get("perf/steps_per_s")}})

    def _kill(self, tree: list[ProcInfo], t: float, planned: float) -> bool:
        """SIGKILL one random actor (never the learner); False when none is alive to kill."""
        victims = sorted((p for p in tree if killable(p, self.kill_evaluator)), key=lambda p: p.name)
        if not victims:
            return False
        v = self.rng.choice(victims)
        rss = rss_of(v.pid)
        try:
            with open(f"/proc/{v.pid}/comm") as f:  # the pid is still that process (pids are reused)
                if f.read().strip() != v.name:
                    return False
            os.kill(v.pid, signal.SIGKILL)
        except (OSError, ProcessLookupError):
            return False
        k = {"n": len(self.raw["kills"]) + 1, "t": round(t, 2), "planned_t": planned, "name": v.name,
             "pid": v.pid, "role": role_of(v.name), "rss": rss}
        self.raw["kills"].append(k)
        self._awaiting.append(k)
        self._say(t, f"kill #{k['n']}: SIGKILL {v.name} (pid {v.pid}, "
                     f"{(rss or 0) / MIB:.0f} MiB)")
        return True

    def _start(self, cmd: list[str], t: float, log: Any) -> subprocess.Popen:
        """One train process (a segment), in its own process group."""
        rows = len(read_metrics(self.run_dir / "metrics.csv"))
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, process_group=0, env=self.env)
        self.raw["segments"].append({"t": round(t, 2), "pid": proc.pid, "metrics_rows": rows, "command": cmd})
        self._metrics_stamp = None
        return proc

    def _kill_learner(self, proc: subprocess.Popen, tree: list[ProcInfo], t: float, planned: float) -> dict:
        """SIGKILL the learner alone (a crash: no final checkpoint), then wait for its children to
        notice and exit on their own; the ones still alive after orphan_wait_s are SIGKILLed and named."""
        rss = rss_of(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        k = {"n": len(self.raw["learner_kills"]) + 1, "t": round(t, 2), "planned_t": planned, "pid": proc.pid,
             "rss": rss, "exit_code": proc.returncode, "last_metrics": self._last_metrics}
        self._say(t, f"learner kill #{k['n']}: SIGKILL the learner (pid {proc.pid}, {(rss or 0) / MIB:.0f} MiB)")
        children = [p for p in tree if p.pid != proc.pid and p.state != "Z"]
        t0 = time.monotonic()
        k["orphans"] = _reap_orphans(children, proc.pid, self.orphan_wait_s, poll_s=0.2)
        k["children"] = [f"{p.name} (pid {p.pid})" for p in children]
        k["children_exit_s"] = round(time.monotonic() - t0, 2)
        self._say(t + k["children_exit_s"], f"  {len(children) - len(k['orphans'])} of {len(children)} children "
                  f"exited on their own in {k['children_exit_s']:.1f} s"
                  + (f"; SIGKILLed {k['orphans']}" if k["orphans"] else ""))
        self._awaiting = [a for a in self._awaiting if a["t"] > t]  # their replacements died with the learner
        self.raw["learner_kills"].append(k)
        return k

    def _progress(self, t: float) -> None:
        s = self.raw["samples"][-1] if self.raw["samples"] else None
        if s is None:
            return
        tot = role_totals(s)
        n_act = sum(1 for p in s["procs"] if p["role"] == "actors" and p["rss"])
        m = s["metrics"]
        perf = (f"steps {m['steps']:.0f} ({m['steps_per_s'] or 0:.1f}/s) | updates {m['updates'] or 0:.0f}"
                if m else "no metrics yet")
        self._say(t, f"learner {tot.get('learner', 0) / MIB:.0f} MiB | {n_act} actors up, "
                     f"{tot.get('actors', 0) / MIB:.0f} MiB | {perf} | kills {len(self.raw['kills'])}, "
                     f"back {len(self.raw['kills']) - len(self._awaiting)} | load {s['load1']}")

    def _checkpointed_this_segment(self) -> bool:
        """Has the running segment written a checkpoint (latest.json is rewritten with each)?"""
        try:
            mtime = (self.run_dir / "checkpoints" / "latest.json").stat().st_mtime
        except OSError:
            return False
        return mtime - self.raw["wall0"] > self.raw["segments"][-1]["t"]

    def _save(self) -> None:
        write_json(self.out / "soak.json", {"raw": self.raw, "summary": None})

    # ---- the loop
    def run(self) -> dict[str, Any]:
        self.out.mkdir(parents=True, exist_ok=True)
        from .bench.util import machine
        self.raw["machine"] = machine()
        log = open(self.out / "train_output.txt", "w")
        t_start = time.monotonic()
        self.raw["wall0"] = time.time()
        self.raw["started_at"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
        proc = self._start(self.cmd, 0.0, log)
        self.raw["train_pid"] = proc.pid
        self._say(0.0, f"started train (pid {proc.pid}); {len(self.schedule)} kills planned"
                       + (f", learner kills at {', '.join(f'{x:.0f}' for x in self.learner_schedule)} s"
                          if self.learner_schedule else "")
                       + f"; its output goes to {self.out / 'train_output.txt'}")
        pending = list(self.schedule)
        learner_pending = list(self.learner_schedule)
        next_sample, next_minute = 0.0, 60.0
        extra_s = 0.0  # a resumed learner redoes the work since its checkpoint: the budget moves out
        tree: list[ProcInfo] = []
        try:
            while proc.poll() is None:
                t = time.monotonic() - t_start
                tree = self._tree(proc.pid, t)
                if learner_pending and t >= learner_pending[0]:
                    if self._checkpointed_this_segment():  # else a resume would start nowhere: wait
                        k = self._kill_learner(proc, tree, t, learner_pending.pop(0))
                        t = time.monotonic() - t_start
                        log.flush()
                        proc = self._start(self.resume_cmd, t, log)
                        k["resumed_t"] = round(t, 2)
                        extra_s += t - k["t"] + self.grace_s  # downtime + redoing what the checkpoint lacked
                        self._say(t, f"  resumed: train --resume (pid {proc.pid})")
                        continue
                if pending and t >= pending[0]:
                    if t > self.duration_s - self.quiet_tail_s:
                        pending.clear()  # postponed into the quiet tail: skip
                    elif self._kill(tree, t, pending[0]):
                        pending.pop(0)
                if t >= next_sample:
                    self._sample(tree, t)
                    next_sample += self.sample_s
                if t >= next_minute:
                    self._progress(t)
                    self._save()
                    next_minute += 60.0
                if t > self.duration_s + self.grace_s + extra_s:
                    self._say(t, "train is past its budget + grace; stopping it")
                    self.raw["timed_out"] = True
                    _stop_group(proc)
                    break
                time.sleep(self.tick_s)
        except KeyboardInterrupt:
            self.raw["interrupted"] = True
            self._say(time.monotonic() - t_start, "interrupted: stopping train (SIGINT: it checkpoints)")
            _stop_group(proc)
        finally:
            proc.wait()
            log.close()
        self.raw["exit_code"] = proc.returncode
        self.raw["wall_s"] = round(time.monotonic() - t_start, 2)
        self.raw["orphans"] = _reap_orphans(tree, proc.pid)
        self._say(self.raw["wall_s"], f"train exited with code {proc.returncode}")
        self._save()
        return self.raw


def _stop_group(proc: subprocess.Popen, wait_s: float = 60.0) -> None:
    """SIGINT to train's group (the learner writes a final checkpoint), SIGKILL if it lingers."""
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(wait_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _reap_orphans(last_tree: Iterable[ProcInfo], root: int, wait_s: float = 15.0, poll_s: float = 0.5) -> list[str]:
    """Children of train still alive after it exited (reparented, so found by pid + name):
    given `wait_s` to exit on their own (looked at every `poll_s`), then SIGKILLed. A non-empty
    list is a trainer bug."""
    left = [p for p in last_tree if p.pid != root and p.state != "Z"]
    deadline = time.monotonic() + wait_s
    alive: list[ProcInfo] = []
    while True:
        table = process_table()
        alive = [p for p in left if p.pid in table and table[p.pid].name == p.name and table[p.pid].state != "Z"]
        if not alive or time.monotonic() > deadline:
            break
        time.sleep(poll_s)
    for p in alive:
        try:
            os.kill(p.pid, signal.SIGKILL)
        except OSError:
            pass
    return [f"{p.name} (pid {p.pid})" for p in alive]


# ----------------------------------------------------------------- outputs


def _mib(v: float | None) -> str:
    return "-" if v is None else f"{v / MIB:.0f}"


def _num(v: float | None, fmt: str = ".1f") -> str:
    return "-" if v is None else format(v, fmt)


def render_md(raw: dict[str, Any], s: dict[str, Any]) -> str:
    """soak.md: verdict, the summary table, memory, and one row per kill."""
    u = s["updates"]
    st = raw["settings"]
    dropped = u.get("dropped")
    mach = raw.get("machine", {})
    code = mach.get("code", {})
    changed = code.get("uncommitted") or []
    by_who: dict[str, int] = {}
    for r in s.get("restart_lines", []):
        key = f"{r['name']} ({r['why']})"
        by_who[key] = by_who.get(key, 0) + 1
    nl = len(s.get("learner_kills", []))
    lines = [f"# Soak: {s['minutes']:.1f} min of {s['algo']}, actors SIGKILLed every "
             f"{st.get('kill_every', '?')} s" + (f", the learner {nl} time(s)" if nl else ""), "",
             f"Started {raw.get('started_at', '?')}; code {code.get('commit', '?')}"
             f"{f' + uncommitted {changed}' if changed else ''}; {mach.get('nproc', '?')} CPUs "
             f"({mach.get('cpu', '?')}), load at start {mach.get('load_average_start', '?')}; "
             f"transport.max_restarts = {st.get('max_restarts', '?')}.", "",
             "```", " ".join(raw["command"]), "```", "",
             *([f"Resumed after each learner kill with `{' '.join(raw['resume_command'])}`.", ""]
               if raw.get("learner_kills") and raw.get("resume_command") else []),
             f"**Verdict: {'FAIL' if s['failures'] else 'PASS'}**"]
    lines += [f"- failure: {f}" for f in s["failures"]] + [f"- warning: {w}" for w in s["warnings"]]
    lines += ["", "| | |", "|---|---|",
              f"| minutes (soak wall clock) | {s['minutes']:.1f} |",
              f"| train exit code | {s['exit_code']} |",
              f"| kills (planned) | {s['kills_done']} ({s['kills_planned']}) |",
              f"| restarts seen in log | {s['restarts_logged']}"
              f"{': ' + ', '.join(f'{k}: {v}' for k, v in sorted(by_who.items())) if by_who else ''} |",
              f"| restarts that came up (victim's name on a new pid) | {s['came_back']} |",
              f"| left down by the supervisor | {len(s['left_down'])} |",
              f"| applied updates (counters.updates) | {u.get('updates', '-')} |",
              f"| sum of contributions | {u.get('contributions_sum', '-')} "
              f"({', '.join(f'actor {k}: {v}' for k, v in sorted(u.get('contributions', {}).items()))}) |",
              f"| lost = contributions - updates | {'-' if u.get('lost') is None else u['lost']} ({u.get('check')}) |",
              f"| dropped, by reason | {dropped if dropped else ('none' if dropped == {} else '-')} |",
              f"| messages lost in transit (gaps in a live actor's sequence numbers) | "
              f"{'-' if u.get('seq_gaps') is None else u['seq_gaps']} |",
              f"| decisions / episodes | {u.get('steps', '-')} / {u.get('episodes', '-')} |"]
    if u.get("transitions") is not None:
        lines.append(f"| transitions accepted into replay, cumulative (Ape-X) | {u['transitions']} |")
    tp = s["throughput"]
    lines += [f"| decisions/s over the whole run | {_num(tp['overall'])} |",
              f"| mean decisions/s after / before an actor kill ({tp['window_s']:.0f} s windows; none near a learner kill) | "
              f"{_num(tp['mean_ratio_after_before'], '.3f')} |"]
    if s.get("rollout_steps"):
        lines += ["", f"A kill costs the victim's unsent work (a partial rollout or batch, < {s['rollout_steps']} "
                      "decisions, never sent, so never applied) and its unfinished episode, which the restarted "
                      "actor starts again."]
    mem = s["memory"]
    lines += ["", f"## Memory (RSS, MiB; warm-up {mem['warmup_s']:.0f} s)", "",
              "| role | start | after warm-up | max | end |", "|---|---:|---:|---:|---:|"]
    for role, r in mem["roles"].items():
        if role == "starting":  # transient: only its peak means anything
            lines.append(f"| starting | - | - | {_mib(r['max'])} | - |")
        else:
            lines.append(f"| {role} | {_mib(r['start'])} | {_mib(r['warm'])} | {_mib(r['max'])} | {_mib(r['end'])} |")
    lines += ["", "`actors` is the sum over actor processes (it dips while a victim restarts); `starting` is a "
                  "spawned replacement before it names itself; `other` is multiprocessing's resource tracker.", ""]
    for name, c in mem.get("checks", {}).items():
        extra = f", slope {c['slope_mib_per_hour']:+.1f} MiB/h" if "slope_mib_per_hour" in c else ""
        what = "learner" if name == "learner" else "largest single actor process"
        lines.append(f"- {what}: {_mib(c['warm'])} MiB after warm-up, max {_mib(c['max_after_warmup'])} MiB, "
                     f"growth {c['growth'] / MIB:+.1f} MiB (limit {c['limit'] / MIB:.0f} MiB: "
                     f"replay {mem['allowance_bytes'] / MIB:.0f} + tolerance {mem['tolerance_bytes'] / MIB:.0f}"
                     f"{'' if name == 'learner' else ', no replay in actors'}){extra}: {'ok' if c['ok'] else 'GREW'}")
    lines += ["", f"## Kills (decisions/s from metrics.csv, {tp['window_s']:.0f} s before / after)", "",
              "| # | at (min) | victim | pid | RSS MiB | restart logged (s after) | back as pid (s after) | "
              "before | after | after/before |", "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for k in s["kills"]:
        t = k["throughput"]
        back = f"{k['back_pid']} ({k['back_after_s']:.1f})" if k["back_pid"] else "never"
        flag = (" (within a window of a learner kill: not in the mean)" if k.get("overlaps_learner_kill") else
                " (overlaps another kill)" if k["overlaps_other_kill"] else "")
        before = _num(t["before"]) + (f" ({t['before_s']:.0f} s)" if t["before_s"] < tp["window_s"] - 0.5 else "")
        after = _num(t["after"]) + (f" ({t['after_s']:.0f} s)" if t["after_s"] < tp["window_s"] - 0.5 else "")
        lines.append(f"| {k['n']} | {k['t'] / 60:.2f} | {k['name']} | {k['pid']} | {_mib(k.get('rss'))} | "
                     f"{_num(k['logged_after_s'], '.0f')} | {back} | {before} | {after} | "
                     f"{_num(t['ratio'], '.2f')}{flag} |")
    lines += ["", "A window with rows for less than its full length shows its length in parentheses.", ""]
    if s.get("other_restarts"):
        lines += ["Restarts that were not our kills: " + "; ".join(
            f"{r['name']} at {r['t'] / 60:.2f} min ({r['why']})" for r in s["other_restarts"]) + ".", ""]
    if s.get("learner_kills"):
        lines += ["## Learner kills (SIGKILL, then train --resume)", "",
                  "| # | at (min) | learner RSS MiB | children exited on their own (s) | left alive | resumed from | "
                  "down (s) | rolled back: updates / decisions | replay before / refilled after (s) | "
                  "decisions/s before / after |", "|---:|---:|---:|---:|---|---|---:|---|---|---|"]
        for i, k in enumerate(s["learner_kills"], 1):
            rb = (f"{k['rolled_back_updates']} / {k['rolled_back_steps']}" if "rolled_back_updates" in k else "-")
            rep = (f"{k['replay_before']} / {_num(k.get('replay_refill_s'), '.0f')}" if "replay_before" in k else "-")
            lines.append(f"| {i} | {k['t'] / 60:.2f} | {_mib(k.get('rss'))} | {_num(k['children_exit_s'])} | "
                         f"{', '.join(k['orphans']) or 'none'} | {k['checkpoint'] or 'never resumed'} | "
                         f"{_num(k['downtime_s'], '.0f')} | {rb} | {rep} | {_num(k['before'])} / {_num(k['after'])} |")
        lines += ["", "Rolled back: the last metrics.csv row before the kill less the counters of the checkpoint the "
                      "resume started from, so a lower bound (0 when the checkpoint was written after that row); "
                      "that work is lost by design (the learner keeps no "
                      "state between checkpoints) and redone. Down: from the kill to the first row with more "
                      "decisions than the checkpoint. Replay (Ape-X without apex.save_replay): its size before the "
                      "kill, and when it was that full again. The books above are those of the last segment's "
                      "final checkpoint, which carries the counters across resumes.", ""]
    lines += ["Figure: soak.png (top: RSS per role; bottom: decisions/s; red dashed: our kills; grey dotted: "
              "other restarts in the log" + ("; black dash-dot: learner kills" if s.get("learner_kills") else "")
              + ").", ""]
    return "\n".join(lines)


def plot(s: dict[str, Any], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    rss = s["series"]["rss"]
    colors = {"learner": "tab:blue", "actors": "tab:orange", "evaluator": "tab:green", "starting": "tab:purple",
              "other": "tab:gray"}
    for role in ROLES:
        if not any(role in v for _, v in rss):
            continue
        # NaN where the role has no process: a gap, not a line across it (replacements come and go)
        ys = [v[role] / MIB if role in v else float("nan") for _, v in rss]
        style = dict(ls="none", marker="o", ms=3) if role == "starting" else dict(lw=1.2)
        top.plot([t / 60 for t, _ in rss], ys, label=role, color=colors[role], **style)
    top.set_ylabel("RSS (MiB)")
    top.legend(loc="center right", fontsize=8, ncol=5)
    top.grid(alpha=0.3)
    tp = s["series"]["throughput"]
    if tp:
        bottom.plot([t / 60 for t, _ in tp], [v for _, v in tp], lw=1.2, color="black")
    bottom.set_ylabel("decisions/s")
    bottom.set_xlabel("minutes since the soak started")
    bottom.grid(alpha=0.3)
    for k in s["kills"]:
        for ax in (top, bottom):
            ax.axvline(k["t"] / 60, color="tab:red", ls="--", lw=0.8)
        bottom.annotate(k["name"].removeprefix("dtlc-"), (k["t"] / 60, 1), xycoords=("data", "axes fraction"),
                        rotation=90, va="top", ha="right", fontsize=7, color="tab:red")
    for k in s.get("learner_kills", []):
        for ax in (top, bottom):
            ax.axvline(k["t"] / 60, color="black", ls="-.", lw=1.0)
        bottom.annotate("learner", (k["t"] / 60, 1), xycoords=("data", "axes fraction"),
                        rotation=90, va="top", ha="right", fontsize=7, color="black")
    for r in s.get("other_restarts", []):
        for ax in (top, bottom):
            ax.axvline(r["t"] / 60, color="grey", ls=":", lw=0.8)
        bottom.annotate(r["name"].removeprefix("dtlc-"), (r["t"] / 60, 0), xycoords=("data", "axes fraction"),
                        rotation=90, va="bottom", ha="right", fontsize=7, color="grey")
    top.set_title(f"soak: {s['kills_done']} kills, {s['came_back']} came back, lost updates "
                  f"{'-' if s['updates'].get('lost') is None else s['updates']['lost']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(raw: dict[str, Any], summary: dict[str, Any], out: Path) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "soak.json", {"raw": raw, "summary": summary})
    (out / "soak.md").write_text(render_md(raw, summary))
    files = ["soak.json", "soak.md"]
    try:
        plot(summary, out / "soak.png")
        files.append("soak.png")
    except ImportError:
        print("matplotlib is missing: no soak.png (pip install -e '.[plot]')", file=sys.stderr)
    return files


# ----------------------------------------------------------------- the command (dist-tlc soak)
# the training run is this package's own `train` command in a fresh interpreter: it works from an
# installed wheel and from a checkout alike (the package's folder goes on the child's PYTHONPATH)
TRAIN = [sys.executable, "-m", "dist_tlc", "train"]


def train_env() -> dict[str, str]:
    """The environment of the training run: this one, with the folder this dist_tlc was imported from
    first on PYTHONPATH, so the child runs the same code from any working directory."""
    root = str(PACKAGE_ROOT)
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": root + (os.pathsep + path if path else "")}


@dataclass
class SoakPlan:
    """What `plan` made of dist-tlc soak's options: the run's config and --set overrides, the first
    gap between kills, the duration (s) and the actor and learner kill times (s)."""
    cfg: Any
    overrides: dict[str, Any]
    lo: float
    duration: float
    schedule: list[float]
    learner_schedule: list[float]


def plan(args) -> SoakPlan:
    """dist-tlc soak's options checked (SoakError, ConfigError or ValueError saying which) and its
    defaults filled in on `args`; the kill schedules drawn."""
    args.warmup = 120.0 if args.warmup is None else args.warmup
    args.window = 60.0 if args.window is None else args.window
    args.mem_tolerance_mib = 64.0 if args.mem_tolerance_mib is None else args.mem_tolerance_mib
    lo, hi = parse_range(args.kill_every)
    if args.config is None:
        raise SoakError("--config is required (e.g. a3c_tuned)")
    if args.minutes <= 0 or args.workers < 1 or args.sample_every <= 0:
        raise SoakError("--minutes and --sample-every must be > 0 and --workers >= 1")
    if args.out.exists() and any(args.out.iterdir()):
        raise SoakError(f"--out {args.out} exists and is not empty; a soak needs a fresh run directory")
    overrides = parse_overrides(args.set)  # as the run will parse them
    cfg = load_config(args.config, {**overrides, "train.workers": args.workers,
                                    "train.max_minutes": args.minutes})
    duration = 60.0 * args.minutes
    schedule = kill_schedule(lo, hi, duration, args.quiet_tail, args.seed)
    learner_schedule = parse_minutes(args.kill_learner_at, duration - args.quiet_tail)
    if not schedule:
        raise SoakError(f"no kill fits: first gap >= {lo:g} s but killing stops at "
                        f"{duration - args.quiet_tail:g} s; raise --minutes or lower --quiet-tail")
    return SoakPlan(cfg, overrides, lo, duration, schedule, learner_schedule)


def run(args, p: SoakPlan, report_dir: Path) -> int:
    """The soak `args` (dist-tlc soak's options) and `p` describe: the training run started, sampled,
    its processes killed on the schedule, and the report; the exit code (0, 1, or 130 interrupted)."""
    sets = list(args.set)
    needed = restarts_needed(p.lo, p.duration, args.quiet_tail, p.cfg.transport.restart_window_seconds)
    if "transport.max_restarts" not in p.overrides and p.cfg.transport.max_restarts < needed:
        sets.append(f"transport.max_restarts={needed}")  # a soak tests restarts, not the give-up bound
    cmd = [*TRAIN, "--config", str(args.config), "--workers", str(args.workers),
           "--max-minutes", f"{args.minutes:g}", "--run-dir", str(args.out)]
    # the same budget and settings: --max-minutes counts the run's time across resumes
    resume_cmd = [*TRAIN, "--resume", str(args.out), "--workers", str(args.workers),
                  "--max-minutes", f"{args.minutes:g}"]
    for s in sets:
        cmd += ["--set", s]
        resume_cmd += ["--set", s]
    settings = {"kill_every": args.kill_every, "minutes": args.minutes, "workers": args.workers,
                "quiet_tail_s": args.quiet_tail, "sample_s": args.sample_every, "warmup_s": args.warmup,
                "window_s": args.window, "mem_tolerance_mib": args.mem_tolerance_mib,
                "kill_evaluator": args.kill_evaluator, "sets": sets, "kill_learner_at_s": p.learner_schedule,
                "max_restarts": p.cfg.transport.max_restarts if "transport.max_restarts" in p.overrides
                else max(needed, p.cfg.transport.max_restarts)}
    if p.learner_schedule:
        print(f"soak: the learner is SIGKILLed at {', '.join(f'{t:.0f}' for t in p.learner_schedule)} s and resumed")
    print(f"soak: {len(p.schedule)} kills at {', '.join(f'{t:.0f}' for t in p.schedule)} s; "
          f"transport.max_restarts = {settings['max_restarts']}")
    print("run:", " ".join(cmd), flush=True)
    soak = Soak(cmd, args.out, report_dir, p.schedule, args.seed, p.duration, args.quiet_tail,
                kill_evaluator=args.kill_evaluator, sample_s=args.sample_every, grace_s=args.grace,
                settings=settings, echo=lambda line: print(line, flush=True),
                learner_schedule=p.learner_schedule, resume_cmd=resume_cmd, env=train_env())
    raw = soak.run()
    return report(raw, args.out, report_dir, args.window)


def report(raw: dict, run_dir: Path, report_dir: Path, window: float) -> int:
    summary = analyze(raw, run_dir, window_s=window)
    files = write_outputs(raw, summary, report_dir)
    print(f"wrote {', '.join(files)} to {report_dir}")
    print((report_dir / "soak.md").read_text())
    if raw["interrupted"]:
        return 130
    return 1 if summary["failures"] else 0


def reanalyze(run_dir: Path, report_dir: Path, warmup: float | None, tolerance_mib: float | None,
              window: float | None) -> int:
    path = report_dir / "soak.json"
    if not path.is_file():
        raise SoakError(f"{path} not found: --reanalyze needs a soak's soak.json")
    raw = json.loads(path.read_text())["raw"]
    if raw.get("exit_code") is None:
        raise SoakError(f"{path} is from a soak that did not finish (no exit code)")
    st = raw["settings"]
    if warmup is not None:
        st["warmup_s"] = warmup
    if tolerance_mib is not None:
        st["mem_tolerance_mib"] = tolerance_mib
    return report(raw, run_dir, report_dir, st["window_s"] if window is None else window)

