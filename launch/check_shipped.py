#!/usr/bin/env python
"""Do the shipped networks' published baseline episodes still come out the same?

docs/results_network.md's 50-seed tables rest on rows committed under
docs/results_network_<name>/heldout50_rows.json (seeds from 1001000). The baselines in them
(max-pressure, actuated) are deterministic: rerun on the same seeds with the code of today, every
traffic figure should be the same number. If it is, the environment those results were measured
in is unchanged for that network (the learned rows then stand without a rerun); if not, this says
which figures moved, and each baseline's mean delay then and now over the seeds (SUMO's random
draws can change while the level does not: a level that moves means the results need rerunning).

    python launch/check_shipped.py                      # grid4x4, arterial5, grid4x4_peak; 3 seeds each
    python launch/check_shipped.py --networks grid4x4 --seeds 5

Exit code 0 when every figure matches, 1 when one differs.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

ROOT = Path(__file__).resolve().parent.parent
NETWORKS = ("grid4x4", "arterial5", "grid4x4_peak")
BASELINES = ("max-pressure", "actuated")
# the traffic figures of a row (mean_reward is left out: it depends on the reward settings of the
# config the rows were made with, not on the traffic)
FIGURES = ("mean_delay", "mean_waiting_time", "mean_time_loss", "mean_queue", "vehicles_finished",
           "vehicles_unfinished", "vehicles_pending", "teleports", "switches", "forced_switches", "decisions")


def rerun(name: str, seeds: int, out: Path) -> list[dict]:
    # the rows were made on the A3C run's config (its max_red limits max-pressure and shapes the
    # actuated program; --guard-baselines: they were made before baselines ran without it); the
    # vector observation only skips drawing frames no baseline reads
    cmd = [sys.executable, "-m", "dist_tlc", "evaluate", "--config", str(ROOT / "configs" / f"a3c_{name}.toml"),
           "--set", 'env.observation="vector"', "--guard-baselines",
           "--controller", ",".join(BASELINES), "--episodes", str(seeds), "--seed", "1001000", "--json", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{name}: evaluate failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return json.loads(out.read_text())


def compare(name: str, seeds: int, tmp: Path) -> list[str]:
    """Lines of the figures that differ (empty: all the same)."""
    committed = ROOT / "docs" / f"results_network_{name}" / "heldout50_rows.json"
    old = {(r["controller"], r["seed"]): r for r in json.loads(committed.read_text())}
    new = rerun(name, seeds, tmp / f"{name}.json")
    diffs = []
    for r in new:
        o = old.get((r["controller"], r["seed"]))
        if o is None:
            diffs.append(f"{name} {r['controller']} seed {r['seed']}: not in {committed.name}")
            continue
        for f in FIGURES:
            if f in o and abs(float(r[f]) - float(o[f])) > 1e-9 * max(1.0, abs(float(o[f]))):
                diffs.append(f"{name} {r['controller']} seed {r['seed']}: {f} {o[f]:.6g} -> {r[f]:.6g}")
    print(f"{name}: {len(new)} episodes ({', '.join(BASELINES)} x {seeds} seeds from 1001000): "
          + ("every figure the same" if not diffs else f"{len(diffs)} figures differ"), flush=True)
    for c in BASELINES:  # where episodes differ, whether the controller's level moved or only its draws
        was = [old[(c, r["seed"])]["mean_delay"] for r in new if r["controller"] == c and (c, r["seed"]) in old]
        now = [r["mean_delay"] for r in new if r["controller"] == c and (c, r["seed"]) in old]
        if was:
            m0, m1 = sum(was) / len(was), sum(now) / len(now)
            print(f"  {c}: mean_delay {m0:.2f} -> {m1:.2f} s/trip ({m1 / m0:.4f}x) over {len(was)} seeds", flush=True)
    return diffs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--networks", default=",".join(NETWORKS), help=f"comma-separated (default {','.join(NETWORKS)})")
    ap.add_argument("--seeds", type=int, default=3, help="seeds per network, from 1001000 (default 3)")
    args = ap.parse_args()
    names = [n.strip() for n in args.networks.split(",") if n.strip()]
    unknown = [n for n in names if n not in NETWORKS]
    if unknown:
        ap.error(f"unknown network(s) {', '.join(unknown)}; expected {', '.join(NETWORKS)}")
    if not 1 <= args.seeds <= 50:
        ap.error(f"--seeds {args.seeds}: the committed rows have 50 seeds; expected 1-50")
    diffs: list[str] = []
    with tempfile.TemporaryDirectory(prefix="check_shipped_") as tmp:
        for name in names:
            diffs += compare(name, args.seeds, Path(tmp))
    for line in diffs:
        print("  " + line)
    return 1 if diffs else 0


if __name__ == "__main__":
    raise SystemExit(main())
