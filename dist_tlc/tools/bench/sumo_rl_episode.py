"""One sumo-rl episode with random actions, for `dist-tlc bench env` (single-agent, the one-signal
comparison) and `bench grid` (multi-agent, dicts by signal); one JSON line.

    python sumo_rl_episode.py NET ROUTES SECONDS SEED single|multi

Run by its path by the interpreter --sumo-rl-python names, which may have sumo-rl and no dist_tlc:
it imports numpy and sumo_rl only.
"""
import json
import resource
import sys
import time

import numpy as np
from sumo_rl import SumoEnvironment


def episode(net: str, routes: str, seconds: int, seed: int, mode: str) -> dict:
    env = SumoEnvironment(net_file=net, route_file=routes, use_gui=False, num_seconds=seconds, delta_time=5,
                          yellow_time=3, min_green=5, single_agent=mode == "single", sumo_seed=seed,
                          sumo_warnings=False, time_to_teleport=300)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    env.reset(seed=seed)
    n, done = 0, False
    while not done:
        if mode == "single":
            _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
            done = terminated or truncated
        else:
            dones = env.step({ts: int(rng.integers(env.action_spaces(ts).n)) for ts in env.ts_ids})[2]
            done = dones["__all__"] if isinstance(dones, dict) else bool(dones)
        n += 1
    wall = time.perf_counter() - t0
    agents = len(env.ts_ids)
    env.close()
    import sumo_rl
    return {"decisions": n, "agents": agents, "wall_s": wall, "version": getattr(sumo_rl, "__version__", "?"),
            "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


if __name__ == "__main__":
    print(json.dumps(episode(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])))
