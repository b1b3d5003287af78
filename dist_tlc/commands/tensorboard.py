"""Write a run's curves as TensorBoard scalars from its CSVs, for runs trained without
train.tensorboard (runs write them live when the tensorboard package is installed):

  dist-tlc tensorboard runs/a3c-camera-... runs/apex-camera-...
  tensorboard --logdir runs/

Each run gets RUN_DIR/tensorboard/ (rerunning refreshes it); every curve is against environment
decisions (train/steps). Needs pip install tensorboard.
"""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="dist-tlc tensorboard", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    args = ap.parse_args(argv)
    from dist_tlc.tensorboard import TensorBoardMissing
    from dist_tlc.tools.tensorboard import export_run
    failed = 0
    for run in args.run_dirs:
        try:
            logdir, n = export_run(run)
        except TensorBoardMissing as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        except FileExistsError as e:
            print(f"{run}: {e}")
            continue
        except FileNotFoundError as e:
            print(f"error: {e}", file=sys.stderr)
            failed += 1
            continue
        print(f"{run}: {n} scalars -> {logdir}")
    if not failed:
        print(f"view: tensorboard --logdir {args.run_dirs[0] if len(args.run_dirs) == 1 else '<their parent>'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
