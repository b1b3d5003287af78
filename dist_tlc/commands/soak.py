"""Soak benchmark (not in CI): a long training run with actors SIGKILLed at random intervals.

    dist-tlc soak --config a3c_tuned --minutes 30 --workers 2 \
        --kill-every 60:180 --seed 0 --out runs/soak-a3c [--set section.key=value ...]
    dist-tlc soak --config apex_tuned --minutes 30 --kill-evaluator \
        --kill-learner-at 10,20 --out runs/soak-apex      # + evaluator kills, learner kills + --resume
    dist-tlc soak --out runs/soak-a3c --reanalyze     # redo the report from soak.json

Starts `dist-tlc train` (as `python -m dist_tlc train`, its own process group) with --max-minutes, samples the RSS of the learner
and each child and the learner's metrics.csv every --sample-every s, SIGKILLs one random actor
(the evaluator too with --kill-evaluator) at gaps drawn uniformly from --kill-every (seeded), none
in the last --quiet-tail s; with --kill-learner-at, SIGKILLs the learner itself at those minutes
and starts `train --resume RUN_DIR` (same workers, budget and --set). Afterwards it reads events.jsonl, metrics.csv
and the final checkpoint and writes soak.json, soak.md and soak.png into --report-dir (default
RUN_DIR/soak). transport.max_restarts is raised to what the schedule needs unless --set gives it.

Exit code: 0 pass; 1 when the training run failed, an applied update is lost (A3C: sum(contributions) !=
updates) or a killed actor never came back; 2 for bad input (one error line); 130 interrupted.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import dist_tlc
from dist_tlc.config import ConfigError, load_config, parse_overrides
from dist_tlc.tools.soak import (Soak, SoakError, analyze, kill_schedule, parse_minutes, parse_range,
                                 restarts_needed,
                                 write_outputs)

# the training run is this package's own `train` command in a fresh interpreter: it works from an
# installed wheel and from a checkout alike (the package's folder goes on the child's PYTHONPATH)
TRAIN = [sys.executable, "-m", "dist_tlc", "train"]


def train_env() -> dict[str, str]:
    """The environment of the training run: this one, with the folder this dist_tlc was imported from
    first on PYTHONPATH, so the child runs the same code from any working directory."""
    root = str(Path(dist_tlc.__file__).resolve().parent.parent)
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": root + (os.pathsep + path if path else "")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", help="TOML config for the run (required unless --reanalyze)")
    ap.add_argument("--out", required=True, type=Path, metavar="RUN_DIR", help="run directory to create")
    ap.add_argument("--minutes", type=float, default=30.0, help="the run's --max-minutes (default 30)")
    ap.add_argument("--workers", type=int, default=2, help="actor processes (default 2)")
    ap.add_argument("--kill-every", default="60:180", metavar="LO:HI", help="seconds between kills (default 60:180)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill schedule and victims (not of training)")
    ap.add_argument("--kill-evaluator", action="store_true", help="the evaluator may be a victim too")
    ap.add_argument("--kill-learner-at", default="", metavar="MIN[,MIN...]",
                    help="also SIGKILL the learner at these soak minutes and resume it with train --resume")
    ap.add_argument("--quiet-tail", type=float, default=120.0, help="no kills in the last this many s (default 120)")
    ap.add_argument("--sample-every", type=float, default=5.0, help="seconds between RSS samples (default 5)")
    ap.add_argument("--warmup", type=float, help="memory growth counts from this many s on (default 120)")
    ap.add_argument("--window", type=float, help="throughput window before/after a kill, s (default 60)")
    ap.add_argument("--mem-tolerance-mib", type=float, help="RSS growth tolerated on top of replay (default 64)")
    ap.add_argument("--grace", type=float, default=300.0, help="s past --minutes before the run is stopped (default 300)")
    ap.add_argument("--report-dir", type=Path, help="where soak.json/.md/.png go (default RUN_DIR/soak)")
    ap.add_argument("--reanalyze", action="store_true", help="only rebuild the report from REPORT_DIR/soak.json")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="passed on to the run")
    args = ap.parse_args(argv)
    report_dir = args.report_dir or args.out / "soak"
    try:
        if args.reanalyze:  # the soak's own settings unless given again now
            return reanalyze(args.out, report_dir, args.warmup, args.mem_tolerance_mib, args.window)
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
    except (SoakError, ConfigError, ValueError) as e:
        print(f"error: {e}".replace("\n", " "), file=sys.stderr)
        return 2
    sets = list(args.set)
    needed = restarts_needed(lo, duration, args.quiet_tail, cfg.transport.restart_window_seconds)
    if "transport.max_restarts" not in overrides and cfg.transport.max_restarts < needed:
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
                "kill_evaluator": args.kill_evaluator, "sets": sets, "kill_learner_at_s": learner_schedule,
                "max_restarts": cfg.transport.max_restarts if "transport.max_restarts" in overrides
                else max(needed, cfg.transport.max_restarts)}
    if learner_schedule:
        print(f"soak: the learner is SIGKILLed at {', '.join(f'{t:.0f}' for t in learner_schedule)} s and resumed")
    print(f"soak: {len(schedule)} kills at {', '.join(f'{t:.0f}' for t in schedule)} s; "
          f"transport.max_restarts = {settings['max_restarts']}")
    print("run:", " ".join(cmd), flush=True)
    soak = Soak(cmd, args.out, report_dir, schedule, args.seed, duration, args.quiet_tail,
                kill_evaluator=args.kill_evaluator, sample_s=args.sample_every, grace_s=args.grace,
                settings=settings, echo=lambda line: print(line, flush=True),
                learner_schedule=learner_schedule, resume_cmd=resume_cmd, env=train_env())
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
    import json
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


if __name__ == "__main__":
    sys.exit(main())
