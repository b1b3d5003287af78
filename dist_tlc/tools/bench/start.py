"""`dist-tlc bench start`: how long a run's processes take to start, spawned or forked from the fork
server (dist_tlc.procs). Each child imports what an actor imports before its environment
(dist_tlc.wiring: torch, zmq, the training modules) and reports; the figure is the wall time from
the first start to the last report, per process count and start method, methods alternating,
median over --repeats. A fresh fork server per figure (its own import is part of the figure).
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from typing import Any

from .util import machine, write_json


def child(queue: Any) -> None:
    """One started process: what an actor imports before its environment, then its report."""
    import dist_tlc.wiring  # noqa: F401  (imported for its cost)
    queue.put(os.getpid())


# one figure in a fresh interpreter (its own fork server); child is imported, so a spawned child finds it
_ONE = r"""
import sys, time
from dist_tlc import procs
from dist_tlc.tools.bench.start import child

if __name__ == "__main__":
    n = int(sys.argv[1])
    ctx = procs.context()
    q = ctx.Queue()
    t = time.monotonic()
    ps = [procs.process(child, (q,)) for _ in range(n)]
    for p in ps:
        p.start()
    for _ in ps:
        q.get(timeout=900)
    print(time.monotonic() - t)
    for p in ps:
        p.join()
"""


def one(n: int, method: str) -> float:
    """Seconds until n children of a fresh interpreter have started and imported dist_tlc.wiring."""
    env = {**os.environ, "DIST_TLC_START_METHOD": method}
    out = subprocess.run([sys.executable, "-c", _ONE, str(n)], env=env, capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(f"bench start ({method}, {n} processes) failed: {out.stderr[-2000:]}")
    return float(out.stdout.split()[-1])


def cmd_start(args: argparse.Namespace) -> int:
    methods = ["spawn", "forkserver"]
    results: dict[str, Any] = {"machine": machine(), "rows": []}
    print(f"{'processes':>9} | {'spawn s':>8} | {'fork server s':>13} | ratio")
    for n in args.processes:
        times: dict[str, list[float]] = {m: [] for m in methods}
        for _ in range(args.repeats):
            for m in methods:
                times[m].append(one(n, m))
        med = {m: statistics.median(v) for m, v in times.items()}
        row = {"processes": n, **{f"{m}_s": med[m] for m in methods}, "runs": times,
               "ratio": med["spawn"] / med["forkserver"]}
        results["rows"].append(row)
        print(f"{n:>9} | {med['spawn']:>8.2f} | {med['forkserver']:>13.2f} | {row['ratio']:.1f}x", flush=True)
    write_json(args, results)
    return 0
