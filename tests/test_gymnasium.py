"""The single-signal env as a real gymnasium.Env (issue 14): Gymnasium's own checker, the registered
ids, seeding, the episode metrics' own info key, Gymnasium's RecordEpisodeStatistics (CleanRL wraps
every env in it) and Stable-Baselines3 PPO through SubprocVecEnv. Real libsumo.

Gymnasium's checker runs with its defaults: its render and close checks build a second env from
the spec while the first is open, which then runs over TraCI (docs/python_api.md; more in
tests/test_multi_env.py)."""
from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dist_tlc  # noqa: F401  (registers dist_tlc/Paper-v0 and dist_tlc/Junction-v0)

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("observation", ["camera", "vector"])
def test_gymnasiums_checker_passes(observation):
    env = gymnasium.make("dist_tlc/Paper-v0", observation=observation, episode_seconds=100, render_mode="rgb_array")
    try:
        assert isinstance(env.unwrapped, gymnasium.Env)
        check_env(env.unwrapped)  # every check: the render modes' and close's envs come beside this one
        env.reset(seed=1)
        picture = env.render()
        assert picture.shape == (128, 128, 3) and picture.dtype == np.uint8
        assert env.metadata["render_fps"] > 0
    finally:
        env.close()
    env.close()  # twice is fine


def test_an_unseeded_first_reset_draws_its_seed_and_later_ones_follow_it():
    seeds = []
    for _ in range(2):
        env = gymnasium.make("dist_tlc/Paper-v0", observation="vector", episode_seconds=50)
        env.reset()
        first = env.unwrapped.network.seed
        env.reset()
        assert env.unwrapped.network.seed == first + 1
        env.reset(seed=7)
        assert env.unwrapped.network.seed == 7
        env.close()
        seeds.append(first)
    assert seeds[0] != seeds[1], "two envs started without a seed must not see the same traffic"


def test_a_users_junction_by_keyword_arguments():
    from pathlib import Path
    cfg = Path(__file__).resolve().parent.parent / "configs" / "nets" / "four_phase" / "four_phase.sumocfg"
    env = gymnasium.make("dist_tlc/Junction-v0", sumocfg=str(cfg), observation="vector", episode_seconds=60)
    try:
        obs, info = env.reset(seed=0)
        assert env.action_space.n == 4 and obs.shape == env.observation_space.shape
    finally:
        env.close()


def test_record_episode_statistics_works_and_our_metrics_have_their_own_key():
    env = gymnasium.wrappers.RecordEpisodeStatistics(
        gymnasium.make("dist_tlc/Paper-v0", observation="vector", episode_seconds=100))
    try:
        env.reset(seed=0)
        done, steps, info = False, 0, {}
        while not done:
            _, _, term, trunc, info = env.step(env.action_space.sample())
            done, steps = term or trunc, steps + 1
        assert info["episode"]["l"] == steps  # Gymnasium's own record
        assert info["episode_metrics"]["decisions"] == steps and "mean_waiting_time" in info["episode_metrics"]
    finally:
        env.close()


def _paper_camera():
    import dist_tlc  # noqa: F401  (a spawned worker imports afresh)
    return gymnasium.make("dist_tlc/Paper-v0", episode_seconds=100)


@pytest.mark.slow
def test_stable_baselines3_ppo_trains_on_the_camera_env_in_two_subprocesses():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import SubprocVecEnv
    vec = SubprocVecEnv([_paper_camera, _paper_camera], start_method="spawn")
    try:
        obs = vec.reset()
        assert obs.shape == (2, 4, 128, 128)
        model = sb3.PPO("CnnPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, seed=0, verbose=0)
        model.learn(total_timesteps=128)
        assert model.num_timesteps >= 128
        seeds = vec.get_attr("network")
        assert len({n.seed for n in seeds}) == 2, "each worker drew its own scenario seed"
    finally:
        vec.close()
