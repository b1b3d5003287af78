"""Shared by the learning tests: train in debug mode on one-axis demand, compare with random."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dist_tlc.config import load_config
from dist_tlc.episodes import run_episodes
from dist_tlc.policy import GreedyPolicy
from dist_tlc.rundir import RunDir
from dist_tlc.wiring import run_debug

SMOKE = Path(__file__).resolve().parent.parent / "configs" / "smoke.toml"
EVAL_SEEDS = [1_000_000, 1_000_001]


def one_axis_cfg(tmp_path: Path, algo: str, steps: int):
    # ns_only: all traffic N<->S. An untrained network here prefers the EW green (90 s waiting),
    # random control gives ~19 s, keeping NS green gives 0 s: the test needs real learning.
    return load_config(SMOKE, {
        "scenario.demand": "ns_only", "env.reward": "queue", "env.reward_scale": 0.1,
        "train.algo": algo, "train.max_steps": steps, "train.eval_every_episodes": 0,
        "train.log_every_seconds": 600.0, "train.runs_dir": str(tmp_path),
        "a3c.lr": 3e-4, "a3c.rollout_steps": 8, "a3c.gamma": 0.9,
        "apex.lr": 3e-4, "apex.min_replay": 100, "apex.capacity": 5000, "apex.n_step": 3, "apex.gamma": 0.9,
        "apex.target_sync_every": 100, "apex.send_every": 8, "apex.double": True})


def random_waiting(env, seeds, rng_seed=0) -> float:
    rng = np.random.default_rng(rng_seed)
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        while True:
            _, _, term, trunc, info = env.step(int(rng.integers(env.n_actions)))
            if term or trunc:
                out.append(info["episode_metrics"]["mean_waiting_time"])
                break
    return float(np.mean(out))


def train_and_compare(tmp_path: Path, algo: str, steps: int) -> tuple[float, float]:
    """(trained greedy mean waiting time, random mean waiting time) on held-out seeds."""
    from dist_tlc.env import make_signal_env
    cfg = one_axis_cfg(tmp_path, algo, steps)
    learner = run_debug(cfg, RunDir(tmp_path / f"{algo}-run"), echo=False)
    assert learner.core.updates > 0
    with make_signal_env(cfg) as env:
        trained = float(np.mean([r["mean_waiting_time"] for r in run_episodes(env, GreedyPolicy(learner.core.model), EVAL_SEEDS)]))
        rand = random_waiting(env, EVAL_SEEDS)
    return trained, rand
