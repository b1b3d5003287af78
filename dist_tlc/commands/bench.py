#!/usr/bin/env python
"""Benchmarks, one subcommand each.

    dist-tlc bench env --seconds 3600 --repeats 3 [--sumo-rl-python PATH]
    dist-tlc bench a3c --seconds 45 --repeats 2 [--rollouts 60]
    dist-tlc bench apex --seconds 45 --repeats 2 [--learner-rounds 5 --learner-seconds 8]
    dist-tlc bench scale --actors 1,2,4,8,16,32,64 --seconds 12 [--algo a3c|apex|both --rate R --json OUT --plot OUT.png]
                         [--processes P --forwarder --bare-seconds S]
    dist-tlc bench prefetch --batch-sizes 32,256 --seconds 5 --rounds 3 [--device cuda --json OUT]
    dist-tlc bench start --processes 2,8,32 --repeats 3 [--json OUT]

`env`: decisions per second of SignalEnv on the paper scenario with random actions in one
process, with camera and with vector observations; and, when sumo-rl is importable by the
interpreter --sumo-rl-python (default: this one), sumo-rl's SumoEnvironment on the same network
and the same generated route file, same simulated seconds, in a subprocess (libsumo holds one
simulation per process). Each figure is the median over --repeats runs of reset + one episode.

`a3c`: whole-system decisions/s of the distributed trainer with 1 and 2 actor processes, runs
alternating (1, 2, 1, 2, ...); and, in this process over real zmq endpoints on loopback, what one
actor spends per gradient message on serialization + zmq vs its rollout (collect).

`apex`: replay bytes per stored 128x128 transition (allocated, and as RSS growth), the capacity
that fits in 24 GiB; learner updates/s of the real path (replay, ingest, publish) vs a bare PyTorch
loop on random tensors, alternating; whole-system decisions/s with 1 and 2 actor processes.

`scale`: the real learner (its own step loop, tcp loopback) against 1, 2, 4, ... synthetic actors
sending canned but valid messages at a set rate: per actor count messages/s offered, ingested and
applied, updates/s, staleness, drops, CPU, broadcast bytes/s, the learner's efficiency against its
bare loop, and the knee (dist_tlc/tools/bench/scale.py says what each figure is).
`prefetch`: Ape-X learner updates/s with the minibatch drawn inline vs by the sampler thread
(`apex.prefetch`), per batch size, on this machine's CPU: the paper's camera observation (128x128,
stack 4) on a full replay of synthetic transitions, rounds alternating inline, prefetch, ...;
figures are medians and the gain is the median of the paired rounds' ratio. Updates only (no
ingest, no publish: `apex` times those).

`start`: seconds to start N processes that import what an actor imports, spawned or forked.
This module parses the arguments; the benchmarks are dist_tlc/tools/bench/ (env and grid in
simulation.py, a3c, apex and prefetch in trainer.py, scale in scale.py, start in start.py).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dist_tlc.config import shipped_configs_dir
from dist_tlc.tools.bench import non_negative_float, parts_of, positive_float, positive_int, positive_int_list, run

CONFIGS = shipped_configs_dir()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    env = sub.add_parser("env", help="decisions/s of SignalEnv (camera, vector) and of sumo-rl, one process each")
    env.add_argument("--seconds", type=int, default=3600, help="simulated seconds per episode (default 3600)")
    env.add_argument("--repeats", type=int, default=3, help="episodes per variant; the median is reported")
    env.add_argument("--seed", type=int, default=0, help="scenario seed of the first episode")
    env.add_argument("--sumo-rl-python", default=sys.executable,
                     help="interpreter that can import sumo_rl (default: this one)")
    env.add_argument("--json", type=Path, help="also write the figures to this file")

    grid = sub.add_parser("grid", help="agent-decisions/s and RSS of NetworkEnv (camera, vector) and sumo-rl on "
                                       "generated grids, with bare SUMO's step cost")
    grid.add_argument("--sides", type=lambda t: [int(x) for x in t.split(",")], default=[1, 2, 4, 10],
                      help="grid sides, comma-separated (default 1,2,4,10: 1, 4, 16 and 100 signals)")
    grid.add_argument("--seconds", type=int, default=600, help="simulated seconds per episode (default 600)")
    grid.add_argument("--repeats", type=int, default=3, help="episodes per variant; the median is reported")
    grid.add_argument("--entry-rate", type=float, default=0.08, help="vehicles per second per fringe entry")
    grid.add_argument("--seed", type=int, default=0)
    grid.add_argument("--sumo-rl-python", default=sys.executable, help="interpreter that can import sumo_rl")
    grid.add_argument("--sumo-rl-max-side", type=int, default=10, help="largest grid side sumo-rl runs on")
    grid.add_argument("--json", type=Path, help="also write the figures to this file")

    def trainer_args(p: argparse.ArgumentParser, seconds: float, config: str) -> None:
        p.add_argument("--seconds", type=float, default=seconds, help=f"wall seconds per trainer run (default {seconds:g})")
        p.add_argument("--repeats", type=positive_int, default=2, help="runs per worker count, alternating 1, 2, 1, 2 (median)")
        p.add_argument("--warmup", type=float, default=5.0,
                       help="seconds after the first decision reaches the learner that are left out of the rates")
        p.add_argument("--config", default=str(CONFIGS / config), help=f"TOML config (default configs/{config})")
        p.add_argument("--seed", type=int, default=0, help="train.seed")
        p.add_argument("--json", type=Path, help="also write the raw numbers to this file")

    a3c = sub.add_parser("a3c", help="A3C: decisions/s with 1 and 2 workers; actor serialization + zmq share")
    trainer_args(a3c, 45.0, "a3c_paper.toml")
    a3c.add_argument("--rollouts", type=positive_int, default=60, help="rollouts timed in the actor-cost part (default 60)")
    a3c.add_argument("--profile", type=int, default=0, metavar="N",
                     help="also cProfile the actor's collect and print its N costliest functions")
    a3c.add_argument("--parts", type=parts_of("costs", "scaling"), default="costs,scaling",
                     help="comma-separated subset of: costs, scaling (default both)")
    apex = sub.add_parser("apex", help="Ape-X: replay bytes/transition; learner overhead vs bare PyTorch; decisions/s")
    trainer_args(apex, 45.0, "apex_paper.toml")
    apex.add_argument("--learner-seconds", type=float, default=8.0, help="seconds per real / bare learner round")
    apex.add_argument("--learner-rounds", type=positive_int, default=5, help="real, bare pairs of learner rounds")
    apex.add_argument("--capacity", type=int, default=20000, help="replay capacity of the memory and learner parts")
    apex.add_argument("--min-replay", type=int, default=200, help="apex.min_replay of the trainer runs")
    apex.add_argument("--budget-gib", type=float, default=24.0, help="memory of the capacity figure (default 24 GiB)")
    apex.add_argument("--margin-gib", type=float, default=2.0, help="safety margin kept free in the capacity figure")
    apex.add_argument("--parts", type=parts_of("memory", "learner", "scaling"), default="memory,learner,scaling",
                      help="comma-separated subset of: memory, learner (with the capacity figure), scaling")
    scale = sub.add_parser("scale", help="synthetic actors against the real learner over tcp: messages/s, updates/s, "
                                         "staleness, drops, CPU, broadcast bytes/s per actor count, and the knee")
    scale.add_argument("--algo", choices=("a3c", "apex", "both"), default="both",
                       help="which learner to load (default both, A3C first)")
    scale.add_argument("--config", default=None, metavar="NAME_OR_PATH",
                       help="config name or TOML path (default a3c_tuned for A3C, apex_tuned for Ape-X)")
    scale.add_argument("--actors", type=positive_int_list, default=[1, 2, 4, 8, 16, 32, 64],
                       help="actor counts, comma-separated (default 1,2,4,8,16,32,64)")
    scale.add_argument("--rate", type=positive_float, default=None,
                       help="messages/s per synthetic actor (default: what a real actor sent in the 30-minute "
                            "learning runs, per the config's decisions per message: about 11 for a3c_tuned, 7 for "
                            "apex_tuned)")
    scale.add_argument("--seconds", type=positive_float, default=12.0, help="measured seconds per actor count (default 12)")
    scale.add_argument("--warmup", type=float, default=2.0,
                       help="seconds after every actor was first heard that are left out (default 2)")
    scale.add_argument("--processes", type=positive_int, default=4,
                       help="processes the synthetic actors are spread over, as threads (default 4; 1 puts every "
                            "actor on one host)")
    scale.add_argument("--forwarder", action="store_true",
                       help="each actor process is one host: one ParamForwarder subscribed to the learner, its "
                            "actors subscribed to it (the learner's parameter peers are then the processes)")
    scale.add_argument("--bare-seconds", type=non_negative_float, default=2.0,
                       help="seconds of the bare loop (the learner core's arithmetic without transport) before "
                            "each actor count, for the bare/s and efficiency columns (default 2; 0: none)")
    scale.add_argument("--seed", type=int, default=0, help="train.seed, and the canned messages' seed")
    scale.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override a config value of the sweeps, repeatable (e.g. a3c.accumulate=16)")
    scale.add_argument("--json", type=Path, help="also write every figure to this file")
    scale.add_argument("--plot", type=Path, help="messages/s and updates/s against actor count (needs matplotlib)")
    pre = sub.add_parser("prefetch", help="Ape-X learner updates/s, minibatch drawn inline vs by the sampler thread")
    pre.add_argument("--batch-sizes", type=positive_int_list, default=[32, 256],
                     help="apex.batch_size values, comma-separated (default 32,256)")
    pre.add_argument("--seconds", type=positive_float, default=5.0, help="seconds per round (default 5)")
    pre.add_argument("--rounds", type=positive_int, default=3, help="inline, prefetch pairs of rounds (default 3)")
    pre.add_argument("--capacity", type=positive_int, default=4000,
                     help="replay capacity, filled before timing (default 4000)")
    pre.add_argument("--config", default=str(CONFIGS / "apex_paper.toml"), help="TOML config (default apex_paper)")
    pre.add_argument("--seed", type=int, default=0)
    pre.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where the learner runs (default cpu)")
    pre.add_argument("--json", type=Path, help="also write the figures to this file")
    start = sub.add_parser("start", help="seconds to start N run processes, spawned or from the fork server")
    start.add_argument("--processes", type=positive_int_list, default=[2, 8, 32], help="counts (default 2,8,32)")
    start.add_argument("--repeats", type=positive_int, default=3, help="runs per figure (default 3)")
    start.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
