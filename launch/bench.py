#!/usr/bin/env python
"""Benchmarks, one subcommand each (others add `a3c`, `apex` beside `env`).

    python launch/bench.py env --seconds 3600 --repeats 3 [--sumo-rl-python PATH]

`env`: decisions per second of SignalEnv on the paper scenario with random actions in one
process, with camera and with vector observations; and, when sumo-rl is importable by the
interpreter --sumo-rl-python (default: this one), sumo-rl's SumoEnvironment on the same network
and the same generated route file, same simulated seconds, in a subprocess (libsumo holds one
simulation per process). Each figure is the median over --repeats runs of reset + one episode.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)

import numpy as np

from dist_tlc.config import Config
from dist_tlc.scenario import paper

# sumo-rl half, run by another interpreter: argv = net, routes, seconds, seed; prints one JSON line
_SUMO_RL_SCRIPT = r"""
import json, sys, time
import numpy as np
from sumo_rl import SumoEnvironment
net, routes, seconds, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
env = SumoEnvironment(net_file=net, route_file=routes, use_gui=False, num_seconds=seconds, delta_time=5,
                      yellow_time=3, min_green=5, single_agent=True, sumo_seed=seed, sumo_warnings=False,
                      time_to_teleport=300)
rng = np.random.default_rng(seed)
t0 = time.perf_counter()
env.reset(seed=seed)
n, done = 0, False
while not done:
    _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
    n, done = n + 1, terminated or truncated
wall = time.perf_counter() - t0
env.close()
import sumo_rl
print(json.dumps({"decisions": n, "wall_s": wall, "version": getattr(sumo_rl, "__version__", "?")}))
"""


def run_signal_env(observation: str, seconds: int, seed: int) -> dict:
    """Reset + one episode of `seconds` simulated seconds with uniformly random actions."""
    from dist_tlc.env import make_env

    cfg = Config()
    cfg.scenario.episode_seconds = seconds
    cfg.env.observation = observation
    rng = np.random.default_rng(seed)
    with make_env(cfg.validate()) as env:
        t0 = time.perf_counter()
        env.reset(seed=seed)
        n, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(env.n_actions)))
            n, done = n + 1, terminated or truncated
        wall = time.perf_counter() - t0
    return {"decisions": n, "wall_s": wall}


def run_sumo_rl(python: str, seconds: int, seed: int, workdir: Path) -> dict:
    """The same episode in sumo-rl, or {"skipped": why}."""
    routes = paper.write_paper_routes(workdir / f"bench_seed{seed}.rou.xml", seed, seconds, Config().scenario.arrival_rate)
    env = dict(os.environ, LIBSUMO_AS_TRACI="1")
    if "SUMO_HOME" not in env:  # sumo-rl insists on it; the eclipse-sumo wheel knows where it is
        try:
            import sumo
            env["SUMO_HOME"] = sumo.SUMO_HOME
        except ImportError:
            pass
    try:
        proc = subprocess.run([python, "-c", _SUMO_RL_SCRIPT, str(paper.PAPER_NET), str(routes), str(seconds),
                               str(seed)], capture_output=True, text=True, env=env)
    except OSError as e:
        return {"skipped": f"cannot run {python}: {e.strerror}"}
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"skipped": f"sumo-rl under {python} failed: {last}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def median_rate(runs: list[dict]) -> float:
    return statistics.median(r["decisions"] / r["wall_s"] for r in runs)


def cmd_env(args: argparse.Namespace) -> int:
    # variants take turns within each repeat, so a load spike on a shared machine hits all of them
    runs: dict[str, list[dict]] = {"camera": [], "vector": [], "sumo-rl": []}
    with tempfile.TemporaryDirectory(prefix="dist_tlc_bench_") as tmp:
        for i in range(args.repeats):
            for observation in ("camera", "vector"):
                runs[observation].append(run_signal_env(observation, args.seconds, args.seed + i))
            if not any("skipped" in r for r in runs["sumo-rl"]):
                runs["sumo-rl"].append(run_sumo_rl(args.sumo_rl_python, args.seconds, args.seed + i, Path(tmp)))
    results: dict[str, float] = {}
    for observation in ("camera", "vector"):
        rate = results[f"SignalEnv ({observation} obs)"] = median_rate(runs[observation])
        print(f"SignalEnv, {observation} obs: {rate:8.1f} decisions/s "
              f"({runs[observation][0]['decisions']} decisions per run, median of {args.repeats})")
    theirs = runs["sumo-rl"]
    if any("skipped" in r for r in theirs):
        print(f"sumo-rl: skipped ({next(r['skipped'] for r in theirs if 'skipped' in r)})")
    else:
        rate = results[f"sumo-rl {theirs[0]['version']} SumoEnvironment"] = median_rate(theirs)
        print(f"sumo-rl {theirs[0]['version']}:       {rate:8.1f} decisions/s ({theirs[0]['decisions']} decisions per run)")
        for observation in ("camera", "vector"):
            print(f"ratio SignalEnv {observation} / sumo-rl: {results[f'SignalEnv ({observation} obs)'] / rate:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"seconds": args.seconds, "repeats": args.repeats, "machine": platform.processor()
                                         or platform.machine(), "cpus": os.cpu_count(), "decisions_per_s": results}, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    env = sub.add_parser("env", help="decisions/s of SignalEnv (camera, vector) and of sumo-rl, one process each")
    env.add_argument("--seconds", type=int, default=3600, help="simulated seconds per episode (default 3600)")
    env.add_argument("--repeats", type=int, default=3, help="episodes per variant; the median is reported")
    env.add_argument("--seed", type=int, default=0, help="scenario seed of the first episode")
    env.add_argument("--sumo-rl-python", default=sys.executable,
                     help="interpreter that can import sumo_rl (default: this one)")
    env.add_argument("--json", type=Path, help="also write the figures to this file")
    env.set_defaults(run=cmd_env)
    args = ap.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
