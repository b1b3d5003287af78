#!/usr/bin/env python
"""A digest of what the trainer learns in debug mode: run it on two checkouts and diff the output.

    python launch/trainer_digest.py > new.json
    cp launch/trainer_digest.py ../old_checkout/launch/
    (cd ../old_checkout && PYTHONPATH=. python launch/trainer_digest.py) > old.json && diff old.json new.json

For A3C and Ape-X on the paper config: `launch/train.py --debug` (learner and one actor in one
process, deterministic for a seed) for a fixed number of decisions, then a hash of every tensor
of the last checkpoint's model and of the per-episode results (seed, steps, updates, waiting
time, queue, reward, ...) that both checkouts write. Identical output means a change kept the
single-signal trainer exactly as it was, so the paper scenario's figures (docs/results.md)
still stand without a rerun; any difference means rerun them.
"""
from __future__ import annotations

import argparse
import csv
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)
import torch

ROOT = Path(__file__).resolve().parent.parent
# Columns of episodes.csv that every checkout since session 2 writes; newer ones are left out.
EPISODE_COLUMNS = ("episodes", "steps", "updates", "actor_id", "param_version", "seed", "mean_queue",
                   "mean_waiting_time", "mean_time_loss", "vehicles_finished", "mean_reward", "teleports")


def digest_run(algo: str, config: str, steps: int) -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix="trainer_digest_") as tmp:
        run_dir = Path(tmp) / "run"
        cmd = [sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(ROOT / config), "--algo", algo,
               "--debug", "--max-steps", str(steps), "--run-dir", str(run_dir)]
        done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"trainer_digest: {' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
        checkpoints = sorted((run_dir / "checkpoints").glob("ckpt_*.pt"))
        if not checkpoints:
            raise SystemExit(f"trainer_digest: {run_dir} wrote no checkpoint")
        state = torch.load(checkpoints[-1], map_location="cpu", weights_only=False)
        model = hashlib.sha256()
        for name in sorted(state["model"]):
            model.update(name.encode())
            model.update(state["model"][name].detach().cpu().contiguous().numpy().tobytes())
        with open(run_dir / "episodes.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        episodes = hashlib.sha256()
        for row in rows:
            episodes.update(json.dumps([row.get(k, "") for k in EPISODE_COLUMNS]).encode())
        return {"checkpoint": checkpoints[-1].name, "updates": int(state["updates"]), "episodes": len(rows),
                "model_sha256": model.hexdigest()[:16], "episodes_sha256": episodes.hexdigest()[:16]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="configs/a3c_paper.toml", help="config, relative to the checkout")
    parser.add_argument("--steps", type=int, default=1500, help="decisions per algorithm (default 1500)")
    args = parser.parse_args()
    out = {f"{args.config}:{algo}": digest_run(algo, args.config, args.steps) for algo in ("a3c", "apex")}
    json.dump(out, sys.stdout, indent=1, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
