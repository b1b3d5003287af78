"""`dist-tlc SUBCOMMAND ...` (and `python -m dist_tlc`): one command for every tool.

    dist-tlc train --config a3c_tuned --workers 2 --max-minutes 15
    dist-tlc evaluate --config grid4x4_baselines --controller actuated,max-pressure --episodes 3
    dist-tlc report runs/a3c-camera-... --out report/
    dist-tlc compare rows.json --against actuated
    dist-tlc bench env | grid | a3c | apex | scale
    dist-tlc soak --config a3c_tuned --minutes 30 --kill-evaluator --kill-learner-at 10,20 --out runs/soak
    dist-tlc tensorboard runs/a3c-camera-...
    dist-tlc keys keys/

--config takes a path or the name of a shipped config (`dist-tlc train --help-config` lists every
key; the shipped configs are listed by `dist-tlc configs`).
"""
from __future__ import annotations

import importlib
import sys

SUBCOMMANDS = {
    "train": "train one learner and N actor processes (or --debug in one process)",
    "evaluate": "run controllers (baselines, checkpoint:RUN) on held-out seeds, one table",
    "report": "Table 1, learning speed, figures (and the network section) of training runs",
    "compare": "the per-episode tail of evaluate --json rows (median, worst, gridlock signs)",
    "bench": "environment and trainer benchmarks",
    "soak": "a long run with actors, evaluators and the learner SIGKILLed on a schedule: restarts, lost work, memory",
    "tensorboard": "a run's curves as TensorBoard scalars, from its CSVs (runs write them live when tensorboard is installed)",
    "keys": "CURVE keys for a learner bound to a non-loopback address",
    "configs": "list the shipped configs (usable by name with --config)",
}


def version() -> str:
    try:
        from importlib.metadata import version as v
        return v("dist_tlc")
    except Exception:  # noqa: BLE001 - a checkout run without installing
        return "unknown (not installed)"


def usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    return ("usage: dist-tlc SUBCOMMAND [options]   (dist-tlc SUBCOMMAND --help for its options)\n\n"
            + "\n".join(f"  {name.ljust(width)}  {text}" for name, text in SUBCOMMANDS.items())
            + "\n\n  --version  the installed version\n")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if argv[0] == "--version":
        print(f"dist-tlc {version()}")
        return 0
    name, rest = argv[0], argv[1:]
    if name == "configs":
        from ..config import shipped_configs, shipped_configs_dir
        print(f"shipped configs ({shipped_configs_dir()}):")
        for c in shipped_configs():
            print(f"  {c}")
        return 0
    if name not in SUBCOMMANDS:
        print(f"error: unknown subcommand {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(f"dist_tlc.commands.{name}")
    sys.argv[0] = f"dist-tlc {name}"  # argparse's prog, in usage lines and errors
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
