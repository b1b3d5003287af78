"""One NetworkEnv episode with random actions, for `dist-tlc bench grid`; one JSON line.

    python -m dist_tlc.tools.bench.grid_episode CONFIG OBSERVATION SEED

Run in a fresh interpreter (libsumo holds one simulation per process, and the RSS is then the env's).
"""
import json
import resource
import sys
import time

import numpy as np

from dist_tlc.config import load_config
from dist_tlc.env import make_network_env


def episode(cfg_path: str, observation: str, seed: int) -> dict:
    cfg = load_config(cfg_path, {"env.observation": observation})
    rng = np.random.default_rng(seed)
    with make_network_env(cfg) as env:
        greens = env.action_mask.sum(axis=1)
        t0 = time.perf_counter()
        _, info = env.reset(seed=seed)
        n = 0
        while "episode_metrics" not in info:
            _, _, _, _, info = env.step(rng.integers(0, greens))
            n += 1
        wall = time.perf_counter() - t0
        agents = env.n_agents
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {"decisions": n, "agents": agents, "wall_s": wall, "peak_rss_bytes": rss,
            "vehicles_finished": info["episode_metrics"]["vehicles_finished"]}


if __name__ == "__main__":
    print(json.dumps(episode(sys.argv[1], sys.argv[2], int(sys.argv[3]))))
