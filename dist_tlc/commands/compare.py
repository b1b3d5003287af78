#!/usr/bin/env python
"""Per-episode comparison of controllers from `dist-tlc evaluate --json` rows: the tail, not the mean.

    dist-tlc compare docs/results_four_phase_heavy_left/heldout.json --against actuated

For each controller: median and worst mean waiting time over its episodes, on how many seeds it
waited longer than the reference controller on the same seed, and how many episodes ended with
more than one vehicle SUMO could not insert (`vehicles_pending`) or a teleport (gridlock signs,
as `dist_tlc.tools.compare.gridlock_signs` counts them), and of those how many had a collision
teleport of SUMO's car-following model as their only sign (no blocked vehicle, at most one
pending: not a jam). A mean with a large std can hide one gridlocked episode among many good
ones; this shows it.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from dist_tlc.tools.compare import episode_tail, read_rows, tail_table_md


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json", type=Path, help="rows written by dist-tlc evaluate --json")
    ap.add_argument("--against", required=True, help="the reference controller's name, as in the rows")
    ap.add_argument("--metric", default="mean_waiting_time")
    args = ap.parse_args(argv)
    try:
        table = episode_tail(read_rows(args.json, args.metric), args.against, args.metric)
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"error: {args.json}: {e}", file=sys.stderr)
        return 2
    print(tail_table_md(table, args.against, args.metric))
    return 0


if __name__ == "__main__":
    sys.exit(main())
