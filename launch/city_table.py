#!/usr/bin/env python
"""The tables of docs/results_cities.md from `dist-tlc evaluate --json` rows (and --csv figures).

    python launch/city_table.py --out docs/results_cities/drt_apex_unseen20.json runs/drt_a.json runs/drt_b.json
    python launch/city_table.py --signals runs/drt_a_signals.csv runs/drt_b_signals.csv

Rows: the parts (e.g. two evaluate processes on seeds 1001000-09 and 1001010-19) merged into one
file, then one line per seed of each controller's network delay (s/trip; the lowest in bold),
blocked teleports and episodes with more than one vehicle locked out, the mean ± std, and for each
learned controller its ratio to each baseline, on how many seeds it was lower and its worst ratio.
Signals: each signal's delay per vehicle (s) with its level of service (episodes.level_of_service) and
its queue, averaged over the parts (each part's figures are means over its episodes).
"""
from __future__ import annotations

import argparse
import collections
import csv
import json
import statistics as st
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.episodes import level_of_service

BASELINES = ("max-pressure", "actuated", "fixed-time", "network-program")


def read_part(part: str) -> list[dict]:
    """A part's rows; PATH@TAG appends ' TAG' to each controller's name (the same controllers run
    under two settings, e.g. rows@all_red=2)."""
    path, _, tag = part.partition("@")
    rows = json.loads(Path(path).read_text())
    return [{**r, "controller": f"{r['controller']} {tag}"} for r in rows] if tag else rows


def rows_table(parts: list[str], out: Path | None) -> str:
    rows = [r for p in parts for r in read_part(p)]
    if out is not None:
        out.write_text(json.dumps(rows, indent=1))
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    by = {(r["controller"], r["seed"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows})
    lines = ["| seed | " + " | ".join(ctrls) + " |", "|---|" + "---:|" * len(ctrls)]
    for s in seeds:
        vals = [by.get((c, s)) for c in ctrls]
        best = min(v["mean_delay"] for v in vals if v)
        cells = []
        for v in vals:
            if not v:
                cells.append("-")
                continue
            t = f"{v['mean_delay']:.2f}"
            t = f"**{t}**" if v["mean_delay"] == best else t
            extra = []
            if v.get("teleports_blocked"):
                extra.append(f"{v['teleports_blocked']} blocked teleports")
            if v.get("vehicles_pending", 0) > 1:
                extra.append(f"{v['vehicles_pending']} locked out")
            if v.get("sim_error"):
                extra.append("SUMO error")
            cells.append(t + (f" ({', '.join(extra)})" if extra else ""))
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    delay = {c: [by[(c, s)]["mean_delay"] for s in seeds if (c, s) in by] for c in ctrls}
    lines.append("| mean ± std | " + " | ".join(
        f"{st.mean(v):.2f} ± {st.stdev(v) if len(v) > 1 else 0.0:.2f}" for v in delay.values()) + " |")
    lines.append("")
    for a in (c for c in ctrls if not c.startswith(BASELINES)):
        for b in (c for c in ctrls if c != a):
            pairs = [(by[(a, s)]["mean_delay"], by[(b, s)]["mean_delay"]) for s in seeds
                     if (a, s) in by and (b, s) in by]
            wins = sum(x < y for x, y in pairs)
            lines.append(f"- {a} against {b}: {st.mean(x for x, _ in pairs) / st.mean(y for _, y in pairs):.3f}x, "
                         f"lower on {wins} of {len(pairs)} seeds, worst ratio {max(x / y for x, y in pairs):.3f}")
    for c in ctrls:
        eps = [by[(c, s)] for s in seeds if (c, s) in by]
        lines.append(f"- {c}: {sum(e.get('teleports_blocked', 0) for e in eps)} blocked teleports over "
                     f"{len(eps)} episodes; {sum(e.get('vehicles_pending', 0) > 1 for e in eps)} episodes "
                     "with more than one vehicle locked out")
    return "\n".join(lines)


def signals_table(parts: list[Path]) -> str:
    rows = [r for p in parts for r in csv.DictReader(p.open())]
    acc = collections.defaultdict(list)
    for r in rows:
        acc[(r["signal"], r["controller"])].append(r)
    ctrls = list(dict.fromkeys(r["controller"] for r in rows))
    lines = ["| signal | " + " | ".join(f"{c}: delay s/veh (LOS), queue" for c in ctrls) + " |",
             "|---|" + "---|" * len(ctrls)]
    for s in dict.fromkeys(r["signal"] for r in rows):
        cells = []
        for c in ctrls:
            rs = acc[(s, c)]
            d = st.mean(float(r["delay_per_vehicle"]) for r in rs)
            cells.append(f"{d:.1f} ({level_of_service(d)}), {st.mean(float(r['mean_queue']) for r in rs):.2f}")
        lines.append(f"| {s if len(s) < 28 else s[:25] + '...'} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("parts", nargs="+", help="evaluate --json files, each PATH or PATH@TAG (TAG appended to its "
                                             "controllers' names), or --csv files with --signals")
    ap.add_argument("--out", type=Path, help="write the merged rows here")
    ap.add_argument("--signals", action="store_true", help="the parts are per-signal CSVs")
    args = ap.parse_args()
    print(signals_table([Path(p) for p in args.parts]) if args.signals else rows_table(args.parts, args.out))


if __name__ == "__main__":
    main()
