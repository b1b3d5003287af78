"""SUMO's own step cost on a network and route file, for `dist-tlc bench grid`: SECONDS steps of
1 s through libsumo and nothing else; one JSON line.

    python bare_sumo.py NET ROUTES SECONDS SEED

Run by its path in a fresh interpreter, so that its RSS is SUMO's: it imports libsumo only.
"""
import json
import resource
import sys
import time

import libsumo


def steps(net: str, routes: str, seconds: int, seed: int) -> dict:
    libsumo.start(["sumo", "-n", net, "-r", routes, "--seed", str(seed), "--no-step-log", "true", "--no-warnings",
                   "true", "--time-to-teleport", "300", "--step-length", "1", "--duration-log.disable", "true"])
    t0 = time.perf_counter()
    for _ in range(seconds):
        libsumo.simulationStep()
    wall = time.perf_counter() - t0
    return {"steps": seconds, "wall_s": wall,
            "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


if __name__ == "__main__":
    print(json.dumps(steps(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))))
