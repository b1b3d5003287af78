#!/usr/bin/env python
"""A digest of what the env produces on fixed episodes: run it on two checkouts and diff the output.

    python launch/env_digest.py > new.json
    (cd ../old_checkout && python launch/env_digest.py) > old.json && diff old.json new.json

For the paper and four-phase configs, camera and vector observations, and the agent / actuated /
network programs: a hash of every observation, the sum of the rewards, and the episode metrics
that existed before the network env (mean queue, waiting time, time loss, vehicles finished /
unfinished / pending, mean reward, teleports, switches, decisions) of two seeded episodes of
400 s with seeded random actions. Identical output means an env change kept every definition.
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import _path  # noqa: F401  (launch/_path.py: lets `python launch/...` run from a checkout without installing)
import numpy as np

from dist_tlc.config import load_config
from dist_tlc.env import make_signal_env

ROOT = Path(__file__).resolve().parent.parent
KEPT = ("mean_queue", "mean_waiting_time", "mean_time_loss", "vehicles_finished", "vehicles_unfinished",
        "vehicles_pending", "mean_reward", "teleports", "switches", "decisions")


def main() -> int:
    out: dict[str, object] = {}
    for config in ("configs/smoke.toml", "configs/a3c_four_phase.toml"):
        for observation in ("camera", "vector"):
            for program in ("agent", "actuated", "network"):
                if program != "agent" and observation == "camera":
                    continue
                cfg = load_config(ROOT / config, {"env.observation": observation, "scenario.episode_seconds": 400})
                digest, rewards = hashlib.sha256(), []
                with make_signal_env(cfg, program=program) as env:
                    rng = np.random.default_rng(0)
                    for seed in (5, 6):
                        obs, info = env.reset(seed=seed)
                        digest.update(np.ascontiguousarray(obs).tobytes())
                        truncated = False
                        while not truncated:
                            action = None if program != "agent" else int(rng.integers(env.n_actions))
                            obs, r, _, truncated, info = env.step(action)
                            digest.update(np.ascontiguousarray(obs).tobytes())
                            rewards.append(r)
                        metrics = info.get("episode_metrics", info.get("episode"))  # the key before session 4: "episode"
                        out[f"{config}:{observation}:{program}:{seed}"] = {k: metrics[k] for k in KEPT}
                out[f"{config}:{observation}:{program}:observations"] = digest.hexdigest()[:16]
                out[f"{config}:{observation}:{program}:reward_sum"] = repr(float(np.sum(rewards)))
    json.dump(out, sys.stdout, indent=0, sort_keys=True)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
