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
import sys
from pathlib import Path

from dist_tlc.config import ConfigError
from dist_tlc.tools.soak import SoakError, plan, reanalyze, run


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
        p = plan(args)  # the options' checks, the defaults, the kill schedules
    except (SoakError, ConfigError, ValueError) as e:
        print(f"error: {e}".replace("\n", " "), file=sys.stderr)
        return 2
    return run(args, p, report_dir)


if __name__ == "__main__":
    sys.exit(main())
