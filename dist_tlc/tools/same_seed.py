"""Same seed, same result: run a baseline's episodes in several fresh processes, each with another
PYTHONHASHSEED and its memory layout moved on purpose, and check that every process gives every
seed the same row, whether the seed ran first in its process or after others.

    python launch/same_seed.py --config CONFIG --controller fixed-time --processes 10 --episodes 5

Each process allocates blocks of random sizes with C's malloc before the simulation starts and
between episodes (as another hash seed, address layout or earlier work would move SUMO's objects),
then runs seeds s, s+1, ..., s+episodes-1. One more process runs the last seed alone. The rows of
one seed must be identical in every metric; the report says which differ and where.
(docs/design.md, "Same seed, same result"; docs/reliability.md)
"""
from __future__ import annotations

import argparse
import ctypes
import hashlib
import json
import os
import random
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from typing import Any

_kept: list[int] = []


def shuffle_heap(rng: random.Random | None) -> None:
    """Allocate a random number of blocks of random sizes and free every third: later allocations
    (SUMO's lanes and vehicles among them) land at other addresses, in another relative order."""
    if rng is None:  # --no-shuffle: the process as it comes
        return
    libc = ctypes.CDLL(None)
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    blocks = [libc.malloc(rng.randint(16, 4096)) for _ in range(rng.randint(0, 20000))]
    for b in blocks[::3]:
        libc.free(b)
    _kept.extend(blocks[1::3] + blocks[2::3])  # kept: freed blocks would be reused in the same places


def episodes_in_this_process(config: str, controller_name: str, heap_seed: int, seeds: list[int],
                             overrides: list[str] = ()) -> list[dict[str, Any]]:
    """The episode rows of `seeds`, one env, a baseline controller (no torch imported)."""
    from ..baselines import Actuated, FixedTime, MaxPressure, NetworkProgram
    from ..config import load_config, parse_overrides
    from ..env import make_network_env

    controllers = {"fixed-time": FixedTime, "max-pressure": MaxPressure, "actuated": Actuated,
                   "network-program": NetworkProgram}
    rng = random.Random(heap_seed) if heap_seed >= 0 else None
    shuffle_heap(rng)
    cfg = load_config(config, parse_overrides(overrides) if overrides else None)
    controller = controllers[controller_name]()
    rows = []
    with make_network_env(cfg, program=controller.program) as env:
        for seed in seeds:
            shuffle_heap(rng)
            obs, info = env.reset(seed=seed)
            controller.reset(env)
            while "episode_metrics" not in info:
                obs, _, _, _, info = env.step(controller.act(obs, info))
            rows.append(info["episode_metrics"])
    return rows


def digest(row: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(row, sort_keys=True).encode()).hexdigest()[:12]


def fresh_process(config: str, controller: str, heap_seed: int, seeds: list[int], hash_seed: int,
                  overrides: list[str] = (), timeout: float = 600) -> list[dict[str, Any]]:
    """episodes_in_this_process in a new interpreter under PYTHONHASHSEED=hash_seed."""
    env = {**os.environ, "PYTHONHASHSEED": str(hash_seed)}
    cmd = [sys.executable, "-m", "dist_tlc.tools.same_seed", "--one-process", "--config", config,
           "--controller", controller, "--heap-seed", str(heap_seed), "--seeds", ",".join(map(str, seeds)),
           *[a for o in overrides for a in ("--set", o)]]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"a probe process failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def check(config: str, controller: str, processes: int, episodes: int, first_seed: int, draw_seed: int = 0,
          overrides: list[str] = (), parallel: int = 2, shuffle: bool = True) -> dict[str, Any]:
    """`processes` fresh processes running seeds first_seed.. (+episodes-1), each with a random hash
    seed and heap seed drawn from draw_seed, and one running the last seed alone. Returns
    {"runs": [(hash_seed, heap_seed, seeds)], "rows": {seed: [row per run that ran it]},
     "differ": {seed: {metric: sorted distinct values}}}."""
    rng = random.Random(draw_seed)
    seeds = [first_seed + k for k in range(episodes)]
    heap = (lambda: rng.randrange(2 ** 31)) if shuffle else (lambda: -1)  # -1: no heap shuffle
    runs = [(rng.randrange(2 ** 32), heap(), seeds) for _ in range(processes)]
    if episodes > 1:
        runs.append((rng.randrange(2 ** 32), heap(), seeds[-1:]))
    with ThreadPoolExecutor(max_workers=parallel) as pool:
        results = list(pool.map(lambda r: fresh_process(config, controller, r[1], r[2], r[0], overrides), runs))
    by_seed: dict[int, list[dict]] = {}
    for (_, _, run_seeds), rows in zip(runs, results):
        for seed, row in zip(run_seeds, rows):
            by_seed.setdefault(seed, []).append(row)
    differ = {}
    for seed, rows in by_seed.items():
        keys = sorted({k for r in rows for k in r})
        bad = {k: sorted({json.dumps(r.get(k), sort_keys=True) for r in rows}) for k in keys}
        bad = {k: v for k, v in bad.items() if len(v) > 1}
        if bad:
            differ[seed] = bad
    return {"runs": runs, "rows": by_seed, "differ": differ}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", required=True)
    p.add_argument("--controller", default="fixed-time",
                   help="fixed-time, max-pressure, actuated or network-program (default fixed-time)")
    p.add_argument("--processes", type=int, default=10)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=0, help="first scenario seed")
    p.add_argument("--draw-seed", type=int, default=0, help="seed of the hash and heap seeds drawn")
    p.add_argument("--no-shuffle", action="store_true",
                   help="leave each process's memory layout as it comes (hash seed and address randomisation only)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--one-process", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--heap-seed", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--seeds", default="", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.one_process:
        rows = episodes_in_this_process(a.config, a.controller, a.heap_seed, [int(s) for s in a.seeds.split(",")],
                                        a.set)
        print(json.dumps(rows))
        return 0
    if a.processes < 1 or a.episodes < 1:
        p.error("--processes and --episodes must be >= 1")
    out = check(a.config, a.controller, a.processes, a.episodes, a.seed, a.draw_seed, a.set, shuffle=not a.no_shuffle)
    print(f"{a.controller} on {a.config}: {a.processes} processes x seeds {a.seed}..{a.seed + a.episodes - 1}"
          f" (+1 process with the last seed alone), a random PYTHONHASHSEED each"
          + ("" if a.no_shuffle else " and a deliberately moved heap layout"))
    print("| seed | runs | distinct rows | mean_delay |")
    print("|---:|---:|---:|---|")
    for seed, rows in sorted(out["rows"].items()):
        delays = sorted({f"{r['mean_delay']:.4f}" for r in rows})
        print(f"| {seed} | {len(rows)} | {len({digest(r) for r in rows})} | {', '.join(delays)} |")
    if out["differ"]:
        for seed, bad in out["differ"].items():
            print(f"seed {seed} differs in: {', '.join(bad)}", file=sys.stderr)
        return 1
    print("identical: every seed gave one row in every process")
    return 0


if __name__ == "__main__":
    sys.exit(main())
