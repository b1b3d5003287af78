#!/usr/bin/env python
"""Report on training runs: the paper's Table 1, learning speed, and Figures 3-5 as PNG plots.

    dist-tlc report runs/a3c-camera-X runs/apex-camera-Y --out report/ --last-k 10 \
        --baselines fixed-time,actuated,max-pressure,random

Writes table1.md/.csv, learning.md, epochs.csv, reward.png, delay.png, queue.png,
delay_vs_time.png and report.md into --out. Baselines run on each run's evaluation seeds with its
scenario and env settings and are cached in OUT/baselines.json (a rerun does not recompute them);
--baseline-json reuses given rows (a baselines.json, or `dist-tlc evaluate --json` rows). A run
directory without config.toml or eval.csv is one error line on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path


from dist_tlc.tools.report import DEFAULT_BASELINES, ReportError, make_report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run directories (config.toml + eval.csv)")
    ap.add_argument("--out", required=True, type=Path, help="folder to write the report into")
    ap.add_argument("--last-k", type=int, default=10, help="Table 1 uses each run's last K evaluated epochs (default 10)")
    ap.add_argument("--baselines", default=",".join(DEFAULT_BASELINES),
                    help=f"comma-separated controller specs, or 'none' (default {','.join(DEFAULT_BASELINES)})")
    ap.add_argument("--baseline-json", type=Path, help="reuse baseline rows from this file instead of evaluating")
    ap.add_argument("--until-minutes", type=float, metavar="M",
                    help="use only the epochs each run evaluated within its first M minutes of wall-clock "
                         "(compares runs of different lengths at one budget)")
    args = ap.parse_args(argv)
    try:  # before any baseline episode: a report without its figures is not one
        import matplotlib  # noqa: F401
    except ImportError:
        print("error: dist-tlc report draws its figures with matplotlib, which is not installed: pip install "
              "matplotlib (a dependency of dist_tlc; from a checkout, pip install -e '.[plot]'); nothing was evaluated",
              file=sys.stderr)
        return 2
    specs = [] if args.baselines.strip().lower() == "none" else [s for s in args.baselines.split(",") if s.strip()]
    # what was typed: `python launch/report.py ...` from a checkout, else the dist-tlc command
    command = shlex.join([sys.executable, *sys.argv] if argv is None else ["dist-tlc", "report", *argv])
    try:
        result = make_report(args.run_dirs, args.out, last_k=args.last_k, baselines=specs,
                             baseline_json=args.baseline_json, command=f"{command}  (in {os.getcwd()})",
                             until_minutes=args.until_minutes)
    except ReportError as e:
        print(f"error: {e}".replace("\n", " "), file=sys.stderr)
        return 2
    print(f"wrote {', '.join(result['files'])} to {args.out}")
    print((args.out / "learning.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
