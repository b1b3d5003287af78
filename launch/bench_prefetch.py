#!/usr/bin/env python
"""Ape-X learner updates/s with the minibatch drawn inline vs by the sampler thread (apex.prefetch),
per batch size, on this machine's CPU (the logic: dist_tlc/tools/bench_util.apex_prefetch_rates).

    python launch/bench_prefetch.py --batch-sizes 32,256 --seconds 5 --rounds 3 [--json OUT]

The paper's camera observation (128x128, stack 4) on a full replay of synthetic transitions;
rounds alternate inline, prefetch, ... and the figures are medians; the gain is the median of the
paired rounds' ratio. Updates only (no ingest, no publish; `launch/bench.py apex` times those).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

from dist_tlc.config import load_config, shipped_configs_dir
from dist_tlc.tools import bench_util


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch-sizes", type=lambda t: [int(x) for x in t.split(",")], default=[32, 256],
                    help="apex.batch_size values, comma-separated (default 32,256)")
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds per round (default 5)")
    ap.add_argument("--rounds", type=int, default=3, help="inline, prefetch pairs of rounds (default 3)")
    ap.add_argument("--capacity", type=int, default=4000, help="replay capacity, filled before timing (default 4000)")
    ap.add_argument("--config", default=str(shipped_configs_dir() / "apex_paper.toml"), help="TOML config")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    args = ap.parse_args()
    cfg = load_config(args.config, {"train.algo": "apex", "scenario.kind": "paper", "env.observation": "camera",
                                    "apex.capacity": args.capacity, "apex.min_replay": 1, "train.seed": args.seed,
                                    "train.device": "cpu"})
    res = {"command": " ".join(sys.argv), "machine": bench_util.machine(),
           **bench_util.apex_prefetch_rates(cfg, args.batch_sizes, args.seconds, args.rounds, args.seed)}
    print(f"Ape-X learner updates/s, inline vs prefetch ({args.rounds} x {args.seconds:g} s rounds each, "
          f"alternating; frames {res['frame_shape']} x {res['stack']}, 1 torch thread):")
    for bs, r in res["by_batch"].items():
        print(f"  batch {bs:>4}: inline {r['inline_updates_per_s']:.2f}/s, prefetch {r['prefetch_updates_per_s']:.2f}/s "
              f"(paired gain {100 * r['gain']:+.1f}%); CPU ms/update inline {r['inline_cpu_ms_per_update']:.1f}, "
              f"prefetch {r['prefetch_cpu_ms_per_update']:.1f}")
    print(f"  load average at the end: {bench_util.load_average()}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
