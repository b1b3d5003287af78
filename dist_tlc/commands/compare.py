#!/usr/bin/env python
"""Per-episode comparison of controllers from `dist-tlc evaluate --json` rows: the tail, not the mean.

    dist-tlc compare docs/results_four_phase_heavy_left/heldout.json --against actuated

For each controller: median and worst mean waiting time over its episodes, on how many seeds it
waited longer than the reference controller on the same seed, and how many episodes ended with
more than one vehicle SUMO could not insert (`vehicles_pending`) or a teleport (gridlock signs,
as `dist_tlc.tools.report.gridlock_signs` counts them), and of those how many had a collision
teleport of SUMO's car-following model as their only sign (no blocked vehicle, at most one
pending: not a jam). A mean with a large std can hide one gridlocked episode among many good
ones; this shows it.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


from dist_tlc.tools.report import episode_tail as compare  # the tail, shared with the report

ROWS = "the rows `dist-tlc evaluate --json FILE` writes: a list of dicts, one per episode, with controller, seed " \
       "and the metrics"


def read_rows(path: Path, metric: str) -> list[dict]:
    """The episode rows of `path`; a file of another kind (a report's baselines.json, a config) is one
    ValueError saying what was expected."""
    data = json.loads(path.read_text())
    if isinstance(data, dict) and isinstance(data.get("entries"), dict):
        raise ValueError(f"this is a report's baseline cache (baselines.json: rows grouped by run and controller), "
                         f"not a list of rows; compare reads {ROWS}")
    if not isinstance(data, list) or not data or not all(
            isinstance(r, dict) and "controller" in r and "seed" in r for r in data):
        got = f"a list of {len(data)}" if isinstance(data, list) else f"a JSON {type(data).__name__}"
        raise ValueError(f"expected {ROWS}; got {got}{' without controller and seed in every item' if data else ''}")
    missing = [r for r in data if metric not in r]
    if missing:
        have = sorted(k for k, v in data[0].items() if isinstance(v, (int, float)) and not isinstance(v, bool))
        raise ValueError(f"--metric {metric}: {len(missing)} of {len(data)} rows have no such column; numeric "
                         f"columns: {', '.join(have)}")
    return data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json", type=Path, help="rows written by dist-tlc evaluate --json")
    ap.add_argument("--against", required=True, help="the reference controller's name, as in the rows")
    ap.add_argument("--metric", default="mean_waiting_time")
    args = ap.parse_args(argv)
    try:
        rows = read_rows(args.json, args.metric)
        table = compare(rows, args.against, args.metric)
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"error: {args.json}: {e}", file=sys.stderr)
        return 2
    print(f"| controller | episodes | median {args.metric} | worst | seeds worse than {args.against} | "
          "episodes with >1 pending or a teleport | of them, a collision the only sign |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for t in table:
        print(f"| {t['controller']} | {t['episodes']} | {t['median']:.2f} | {t['worst']:.1f} | "
              f"{t['worse_than_ref']}/{t['shared_seeds']} | {t['gridlock_signs']} | {t['collision_only']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
