"""`dist-tlc bench env` and `dist-tlc bench grid`: decisions per second of the environments with
random actions, beside sumo-rl's SumoEnvironment and bare SUMO on the same network and routes.

Each episode that needs a process of its own (libsumo holds one simulation per process, and the RSS
of a process is then its own) runs one of the scripts beside this module, which prints one JSON line:
sumo_rl_episode.py (sumo-rl, by the interpreter --sumo-rl-python names, which may have no dist_tlc),
bare_sumo.py (SUMO's own steps, libsumo alone) and grid_episode.py (NetworkEnv, `python -m`).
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
from typing import Any

import numpy as np

from ...config import Config
from ...scenario import paper
from ...scenario.netconvert import sumo_environ
from . import util
from .util import write_json

HERE = Path(__file__).resolve().parent
SUMO_RL_EPISODE = [str(HERE / "sumo_rl_episode.py")]  # argv: net, routes, seconds, seed, "single" | "multi"
BARE_SUMO = [str(HERE / "bare_sumo.py")]  # argv: net, routes, seconds, seed
GRID_EPISODE = ["-m", f"{__package__}.grid_episode"]  # argv: config, observation, seed


def run_signal_env(observation: str, seconds: int, seed: int) -> dict:
    """Reset + one episode of `seconds` simulated seconds with uniformly random actions."""
    from ...env import make_signal_env

    cfg = Config()
    cfg.scenario.episode_seconds = seconds
    cfg.env.observation = observation
    rng = np.random.default_rng(seed)
    with make_signal_env(cfg.validate()) as env:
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
    env = sumo_environ({**os.environ, "LIBSUMO_AS_TRACI": "1"})  # sumo-rl insists on SUMO_HOME
    try:
        proc = subprocess.run([python, *SUMO_RL_EPISODE, str(paper.PAPER_NET), str(routes), str(seconds),
                               str(seed), "single"], capture_output=True, text=True, env=env)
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


# ----------------------------------------------------------------- grid: many signals in one simulation
def _run_json(python: str, script: list[str], args: list[str], env: dict | None = None) -> dict:
    """One episode in a fresh interpreter (`script`: a file beside this one, or -m and its module): its JSON line."""
    try:
        proc = subprocess.run([python, *script, *args], capture_output=True, text=True, env=env)
    except OSError as e:
        return {"skipped": f"cannot run {python}: {e.strerror}"}
    if proc.returncode != 0:
        return {"skipped": f"failed: {(proc.stderr.strip().splitlines() or ['no output'])[-1]}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def cmd_grid(args: argparse.Namespace) -> int:
    """Agent-decisions/s of NetworkEnv (camera, vector) and of sumo-rl's multi-agent SumoEnvironment on
    generated grids of 1, 4, 16, 100 signals, with bare SUMO's own step cost on the same network."""
    env = sumo_environ({**os.environ, "LIBSUMO_AS_TRACI": "1"})  # sumo-rl insists on SUMO_HOME
    results: dict[str, Any] = {"command": " ".join(sys.argv), "machine": util.machine(), "seconds": args.seconds,
                               "repeats": args.repeats, "sizes": {}}
    with tempfile.TemporaryDirectory(prefix="dist_tlc_bench_grid_") as tmp:
        for side in args.sides:
            net, routes = util.build_grid(Path(tmp) / f"g{side}", side, lanes=2, entry_rate=args.entry_rate,
                                                seconds=args.seconds)
            cfg = Path(tmp) / f"g{side}" / "bench.toml"
            cfg.write_text(f'[scenario]\nkind = "files"\nnet_file = "{net}"\nroute_file = "{routes}"\n'
                           f'tls_ids = "all"\nepisode_seconds = {args.seconds}\n'
                           '[env]\ndelta_t = 5\nyellow_time = 3\nmin_green = 5\ntime_to_teleport = 300\n')
            runs: dict[str, list[dict]] = {"camera": [], "vector": [], "sumo-rl": [], "bare SUMO": []}
            for i in range(args.repeats):  # variants take turns, so a load spike hits all of them
                seed = args.seed + i
                for observation in ("camera", "vector"):
                    runs[observation].append(_run_json(sys.executable, GRID_EPISODE, [str(cfg), observation, str(seed)]))
                if side <= args.sumo_rl_max_side:
                    runs["sumo-rl"].append(_run_json(args.sumo_rl_python, SUMO_RL_EPISODE,
                                                     [str(net), str(routes), str(args.seconds), str(seed), "multi"], env))
                runs["bare SUMO"].append(_run_json(sys.executable, BARE_SUMO,
                                                   [str(net), str(routes), str(args.seconds), str(seed)]))
            row: dict[str, Any] = {"signals": side * side}
            for name, rs in runs.items():
                ok = [r for r in rs if "skipped" not in r]
                if not ok:
                    row[name] = {"skipped": rs[0]["skipped"] if rs else "not run"}
                    continue
                if name == "bare SUMO":
                    row[name] = {"us_per_step": 1e6 * statistics.median(r["wall_s"] / r["steps"] for r in ok),
                                 "peak_rss_mib": statistics.median(r["peak_rss_bytes"] for r in ok) / 2**20}
                    continue
                rate = statistics.median(r["decisions"] * r["agents"] / r["wall_s"] for r in ok)
                row[name] = {"agent_decisions_per_s": rate, "decisions_per_s": statistics.median(
                    r["decisions"] / r["wall_s"] for r in ok), "peak_rss_mib": statistics.median(
                    r["peak_rss_bytes"] for r in ok) / 2**20, "runs": ok}
            bare = row["bare SUMO"].get("us_per_step")
            if bare:  # the floor: 5 bare SUMO steps per decision, spread over the agents
                row["bare SUMO"]["agent_decisions_per_s_limit"] = side * side * 1e6 / (5 * bare)
            theirs = row["sumo-rl"].get("agent_decisions_per_s")
            line = [f"{side * side:4d} signals:"]
            for name in ("camera", "vector", "sumo-rl"):
                r = row[name]
                if "skipped" in r:
                    line.append(f"{name} skipped ({r['skipped']})")
                    continue
                ratio = f" ({r['agent_decisions_per_s'] / theirs:.2f}x sumo-rl)" if theirs and name != "sumo-rl" else ""
                line.append(f"{name} {r['agent_decisions_per_s']:8.0f} agent-decisions/s, {r['peak_rss_mib']:.0f} MiB{ratio}")
            if bare:
                line.append(f"bare SUMO {bare:.0f} us/step (limit {row['bare SUMO']['agent_decisions_per_s_limit']:.0f})")
            print(" | ".join(line), flush=True)
            results["sizes"][str(side * side)] = row
    write_json(args, results)
    return 0
