#!/usr/bin/env python
"""Evaluate controllers on K scenario seeds and print one comparison table.

  dist-tlc evaluate --config paper_baselines --controller fixed-time,actuated,max-pressure --episodes 10
  dist-tlc evaluate --controller checkpoint:runs/grid,actuated --episodes 5     # on the run's own config
  dist-tlc evaluate --controller checkpoint:runs/grid/checkpoints/best.pt --seed 1001000 --episodes 50
  dist-tlc evaluate --config grid4x4_baselines --controller max-pressure --map queues.png --json rows.json
  dist-tlc evaluate --config grid4x4_baselines --controller actuated --csv signals.csv --tripinfo trips/ \
      --decisions-csv decisions.csv       # per-signal figures, SUMO's tripinfo per episode, every decision

Controllers: fixed-time, network-program (the network file's own programs), actuated (SUMO's),
max-pressure[:GREENS], random[:SEED], checkpoint:PATH (a .pt file or a run directory, its newest
checkpoint; RUN/checkpoints/best.pt is the evaluated policy that scored best during training).
Without --config, a checkpoint is evaluated on the config it was trained with.

Every controller runs the same seeds (default: from train.eval_seed, which training never uses).
Progress goes to stderr, the table to stdout, rows (one per episode) to --json, the per-signal
figures (queue, delay per vehicle and level of service A-F, switches, green shares) to --csv. A bad config
or scenario (SUMO refusing it included) is one line on stderr and exit code 2. An episode cut
short by a SUMO error is left out of the table, named under it, and makes the exit code 1.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dist_tlc.config import describe
from dist_tlc.episodes import registered_controllers
from dist_tlc.tools.evaluate import run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", help="TOML config, a path or a shipped config's name (default: the first "
                                     "checkpoint's own config, else the built-in defaults)")
    ap.add_argument("--controller", action="append",
                    help=f"controller spec, repeatable or comma-separated: {', '.join(registered_controllers())}")
    ap.add_argument("--episodes", type=int, default=5, help="episodes per controller (default 5)")
    ap.add_argument("--seed", type=int, default=None,
                    help="first scenario seed (default: train.eval_seed, which training never uses)")
    ap.add_argument("--json", type=Path, help="write the rows (a list of dicts) to this file")
    ap.add_argument("--csv", type=Path, metavar="OUT.csv",
                    help="write the per-signal figures to this CSV: one row per controller and signal, the mean over "
                         "episodes of its queue, delay per vehicle, level of service (A-F), vehicles, switches, reward "
                         "and green shares")
    ap.add_argument("--decisions-csv", type=Path, metavar="OUT.csv",
                    help="write every decision to this CSV, one row per decision per signal (like sumo-rl's "
                         "out_csv_name): time, green, switched, queue, waiting seconds added, delay, reward, and the "
                         "network's totals")
    ap.add_argument("--tripinfo", type=Path, metavar="DIR",
                    help="keep SUMO's tripinfo of every episode in DIR/<controller>/seed<N>.xml (vehicles still running "
                         "at the end included); a tripinfo device slows SUMO by about a quarter")
    ap.add_argument("--map", type=Path, metavar="OUT.png",
                    help="draw the network with each controlled junction coloured by its mean queue, one panel "
                         "per controller")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a config value, e.g. --set scenario.episode_seconds=600")
    ap.add_argument("--video", type=Path, metavar="OUT.mp4",
                    help="record each controller's first episode: every signal's camera picture per decision, with "
                         "its green and queue (OUT_<controller>.mp4 for several controllers); .mp4 (H.264, else VP9), "
                         ".webm (VP9) and .gif play in browsers, .avi is Motion-JPEG")
    ap.add_argument("--video-fps", type=float, default=4.0, help="decisions per second of video (default 4)")
    ap.add_argument("--gui", action="store_true",
                    help="run the episodes in SUMO's own window (sumo-gui over TraCI; needs a display)")
    ap.add_argument("--sumo-log", type=Path, metavar="DIR",
                    help="keep SUMO's messages, warnings included, in DIR/<controller>/seed<N>.log (why a vehicle "
                         "teleported: a jam or a collision; emergency braking); SUMO's warnings also reach stderr")
    ap.add_argument("--engine", choices=("isolated", "libsumo"), default="isolated",
                    help="isolated (default): every episode in a fresh sumo process with address randomisation off, "
                         "so a seed gives the same row in any process, the report's included (docs/design.md, 'Same "
                         "seed, same result'); libsumo: in this process, 2-3x faster, rows may differ across processes "
                         "where SUMO's own decisions depend on memory addresses (--gui always runs sumo-gui)")
    ap.add_argument("--guard-baselines", action="store_true",
                    help="run the baselines under the config's env.max_red / env.max_green too (by default a baseline "
                         "runs by its own rules, without the agent's safety limits, as in the report)")
    ap.add_argument("--help-config", action="store_true", help="list every config key with its default and meaning")
    args = ap.parse_args(argv)
    if args.help_config:
        print(describe())
        return 0
    if not args.controller:
        ap.error("--controller is required (e.g. --controller actuated,max-pressure)")
    specs = [s.strip() for item in args.controller for s in item.split(",") if s.strip()]
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    return run(args, specs)


if __name__ == "__main__":
    sys.exit(main())
