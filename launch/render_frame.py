#!/usr/bin/env python
"""Write one busy camera frame as a PNG, upscaled with nearest-neighbour so every pixel shows.

    python launch/render_frame.py --out docs/camera_frame.png

Runs the paper scenario under fixed-time control (30 s greens, so queues build on the red
approaches) and keeps the frame with the most vehicle pixels within --seconds.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

import cv2
import numpy as np

from dist_tlc.baselines import FixedTime
from dist_tlc.camera import VEHICLE
from dist_tlc.config import load_config


def busiest_frame(cfg, seed: int) -> tuple[np.ndarray, float]:
    from dist_tlc.env import make_signal_env

    controller = FixedTime(30)
    best, best_count, best_time = None, -1, 0.0
    with make_signal_env(cfg) as env:
        obs, info = env.reset(seed=seed)
        controller.reset(env)
        while "episode_metrics" not in info:
            obs, _, _, _, info = env.step(controller.act(obs, info))
            count = int((obs[-1] == VEHICLE).sum())
            if count > best_count:
                best, best_count, best_time = obs[-1].copy(), count, info["sim_time"]
    return best, best_time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="TOML config (default: built-in defaults, the paper scenario)")
    ap.add_argument("--out", type=Path, default=Path("docs/camera_frame.png"))
    ap.add_argument("--seconds", type=int, default=300, help="simulated seconds to search for a busy frame")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scale", type=int, default=4, help="nearest-neighbour upscaling factor")
    args = ap.parse_args(argv)
    cfg = load_config(args.config, {"scenario.episode_seconds": args.seconds, "env.observation": "camera"})
    frame, t = busiest_frame(cfg, args.seed)
    big = cv2.resize(frame, None, fx=args.scale, fy=args.scale, interpolation=cv2.INTER_NEAREST)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), big):
        print(f"error: could not write {args.out}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: {frame.shape[1]}x{frame.shape[0]} frame at t={t:.0f} s, x{args.scale} -> "
          f"{big.shape[1]}x{big.shape[0]}, fov +-{cfg.env.fov_m:g} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
