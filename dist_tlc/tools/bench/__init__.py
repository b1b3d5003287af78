"""The benchmarks of `dist-tlc bench` (dist_tlc/commands/bench.py parses their arguments, with the
option types below; `run(args)` calls the subcommand's cmd_<subcommand>(args)):

- simulation.py: `bench env` and `bench grid`, the environments against sumo-rl and bare SUMO,
  with the scripts each episode runs in a fresh interpreter (sumo_rl_episode.py, bare_sumo.py,
  grid_episode.py);
- trainer.py: `bench a3c`, `bench apex` and `bench prefetch`, the real trainer and its parts;
- scale.py: `bench scale`, synthetic actors against the real learner;
- start.py: `bench start`, a run's processes started spawned or from the fork server;
- util.py: what they share (the benchmark config, timers, machine facts, synthetic Ape-X batches).
"""
from __future__ import annotations

import argparse
import importlib

# subcommand -> its module under dist_tlc/tools/bench/, which runs it as cmd_<subcommand>(args)
RUNS = {"env": "simulation", "grid": "simulation", "a3c": "trainer", "apex": "trainer", "prefetch": "trainer",
        "scale": "scale", "start": "start"}


def run(args: argparse.Namespace) -> int:
    """`dist-tlc bench <args.command>`: its benchmark, with the parsed options; the exit code."""
    module = importlib.import_module(f"{__name__}.{RUNS[args.command]}")
    return getattr(module, f"cmd_{args.command}")(args)


def positive_int_list(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers such as 1,2,4, got {text!r}") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers >= 1, got {text!r}")
    return values


def positive_float(text: str) -> float:
    x = float(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text}")
    return x


def non_negative_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not x >= 0 or x == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return x


def parts_of(*known: str):
    def parse(text: str) -> set[str]:
        parts = {x.strip() for x in text.split(",") if x.strip()}
        if not parts or parts - set(known):
            raise argparse.ArgumentTypeError(f"expected a comma-separated subset of {', '.join(known)}, got {text!r}")
        return parts
    return parse


def positive_int(text: str) -> int:
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text}")
    return n
