"""SignalEnv on the real libsumo: spaces, reward sign, determinism, episode bookkeeping, frames."""
from __future__ import annotations

import numpy as np
import pytest

from dist_tlc.camera import VEHICLE
from dist_tlc.config import load_config

pytestmark = pytest.mark.sumo
NS, EW = 0, 1  # the paper program's green phases, in program order


def cfg_with(**overrides):
    base = {"scenario.episode_seconds": 300}
    base.update({k.replace("__", "."): v for k, v in overrides.items()})
    return load_config(None, base)


def make(cfg, program="agent"):
    from dist_tlc.env import make_signal_env
    return make_signal_env(cfg, program=program)


def run_episode(env, actions, seed):
    obs, info = env.reset(seed=seed)
    rewards, infos = [], []
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(r)
        infos.append(info)
        if terminated or truncated:
            break
    return rewards, infos


def test_camera_observation_shapes_and_dtypes():
    cfg = cfg_with()
    with make(cfg) as env:
        assert env.n_actions == 2 and env.action_space.n == 2
        assert env.observation_space.shape == (4, 128, 128)
        obs, info = env.reset(seed=0)
        assert obs.shape == (4, 128, 128) and obs.dtype == np.uint8
        assert env.observation_space.contains(obs)
        obs, r, terminated, truncated, info = env.step(EW)
        assert obs.shape == (4, 128, 128) and obs.dtype == np.uint8
        assert isinstance(r, float) and terminated is False and truncated is False
        for key in ("queue", "delay", "green", "action_pressures", "sim_time", "seed"):
            assert key in info
        assert info["action_pressures"].shape == (2,)
        assert info["sim_time"] == 1 + cfg.env.delta_t


def test_vector_observation_shapes_and_dtypes():
    with make(cfg_with(env__observation="vector")) as env:
        obs, info = env.reset(seed=0)
        assert obs.shape == (len(env.incoming) + 2,) == env.observation_space.shape == (6,)
        assert obs.dtype == np.float32
        np.testing.assert_array_equal(obs[-2:], [1.0, 0.0])  # one-hot of the starting green
        for _ in range(6):
            obs, *_, info = env.step(EW)
        np.testing.assert_array_equal(obs[-2:], [0.0, 1.0])
        assert obs[:4].sum() == info["queue"], "halting vehicles per incoming lane sum to the queue"


def test_delay_drop_reward_sign_on_north_south_traffic():
    """Hold EW green while only N-S traffic arrives: the delay grows (reward <= 0); release it: reward > 0."""
    cfg = cfg_with(scenario__demand="ns_only", scenario__arrival_rate=0.2, env__reward="delay_drop")
    with make(cfg) as env:
        env.reset(seed=1)
        env.step(EW)  # t=1: min_green holds NS for this step
        hold = [env.step(EW) for _ in range(12)]
        queues = [info["queue"] for *_, info in hold]
        assert all(r <= 0 for _, r, *_ in hold), [r for _, r, *_ in hold]
        assert queues[-1] > queues[0] >= 0 and queues[-1] >= 4
        assert sum(r for _, r, *_ in hold) < 0
        release = [env.step(NS)[1] for _ in range(4)]
        assert max(release) > 0, release


def test_same_seed_and_actions_give_identical_rewards_and_metrics():
    cfg = cfg_with(env__observation="vector")
    actions = np.random.default_rng(0).integers(2, size=60).tolist()
    with make(cfg) as env:
        r1, i1 = run_episode(env, actions, seed=4)
        r2, i2 = run_episode(env, actions, seed=4)
        r3, i3 = run_episode(env, actions, seed=5)
    assert r1 == r2
    assert i1[-1]["episode_metrics"] == i2[-1]["episode_metrics"]
    assert r1 != r3, "another seed is another demand"
    with make(cfg) as env:  # a fresh simulation too
        r4, i4 = run_episode(env, actions, seed=4)
    assert r4 == r1 and i4[-1]["episode_metrics"] == i1[-1]["episode_metrics"]


def test_episode_length_and_metrics_on_the_last_step():
    cfg = cfg_with(scenario__episode_seconds=200, env__observation="vector")
    with make(cfg) as env:
        rewards, infos = run_episode(env, [NS, EW] * 1000, seed=2)
    n = cfg.scenario.episode_seconds // cfg.env.delta_t
    assert len(rewards) == n
    assert all("episode_metrics" not in i for i in infos[:-1]) and "episode_metrics" in infos[-1]
    ep = infos[-1]["episode_metrics"]
    for key in ("mean_queue", "mean_waiting_time", "mean_time_loss", "vehicles_finished", "vehicles_unfinished",
                "vehicles_pending", "mean_reward", "teleports", "switches", "decisions", "seed"):
        assert key in ep, key
    assert ep["decisions"] == n and ep["seed"] == 2 and ep["vehicles_finished"] > 0
    assert ep["mean_reward"] == pytest.approx(np.mean(rewards))


def test_frames_show_vehicles_once_traffic_is_present():
    with make(cfg_with()) as env:
        obs, info = env.reset(seed=0)
        for _ in range(10):
            obs, *_, info = env.step(NS)
        assert (obs[-1] == VEHICLE).sum() >= 2 * 2, "at least one car of >= 2x2 px"
        assert not np.array_equal(obs[-1], obs[0]), "the stack holds different instants"
        picture = env.render()  # RGB: the frame in all three channels
        assert picture.shape == (*obs[-1].shape, 3) and all(np.array_equal(picture[..., c], obs[-1]) for c in range(3))


def test_actuated_program_is_stepped_with_none_and_changes_green_itself():
    with make(cfg_with(env__observation="vector"), program="actuated") as env:
        rewards, infos = run_episode(env, [None] * 1000, seed=0)
    assert len(rewards) == 300 // 5 and "episode_metrics" in infos[-1]
    assert {i["green"] for i in infos} == {NS, EW}


def test_a_starved_approach_that_spills_back_shows_as_pending_vehicles():
    """With 40 m arms an approach held red fills to its start within a minute; vehicles that SUMO
    then cannot insert are not in the network, so only vehicles_pending shows them."""
    cfg = cfg_with(scenario__arm_length=40.0, env__observation="vector")
    with make(cfg) as env:
        _, starved = run_episode(env, [NS] * 1000, seed=0)
        _, served = run_episode(env, ([NS] * 3 + [EW] * 3) * 100, seed=0)
    assert starved[-1]["episode_metrics"]["vehicles_pending"] >= 10, starved[-1]["episode_metrics"]  # measured: 39
    assert served[-1]["episode_metrics"]["vehicles_pending"] == 0, served[-1]["episode_metrics"]


def test_network_program_runs_the_plan_in_the_net_file():
    """The paper net's own plan: 42 s of each green, 3 s of yellow, so the green changes every 45 s."""
    with make(cfg_with(env__observation="vector"), program="network") as env:
        rewards, infos = run_episode(env, [None] * 1000, seed=0)
    greens = [i["green"] for i in infos]
    assert len(rewards) == 300 // 5 and set(greens) == {NS, EW}
    changes = [k for k in range(1, len(greens)) if greens[k] != greens[k - 1]]
    assert infos[-1]["episode_metrics"]["switches"] == len(changes) == 6  # at t = 45, 90, ..., 270
    assert all(b - a == 9 for a, b in zip(changes, changes[1:])), "45 s apart: 9 decisions of 5 s"


def test_agent_program_rejects_none_and_a_second_env_in_the_process_runs_over_traci():
    from dist_tlc.env import network_env
    with make(cfg_with()) as env:
        env.reset(seed=0)
        with pytest.raises(ValueError, match="actuated"):
            env.step(None)
        with make(cfg_with()) as second:  # libsumo is taken: its own sumo (tests/test_multi_env.py)
            assert env.network._sumo is network_env.libsumo and second.network._sumo is not network_env.libsumo
    with make(cfg_with()) as env:  # closing the first frees libsumo
        assert env.network._sumo is network_env.libsumo


def test_teleports_split_into_blocked_vehicles_and_collisions():
    """Holding one green of the heavy-left junction with a 30 s teleport time: the vehicles held red
    are teleported as blocked (SUMO's jam/yield/wrong-lane kinds), none as a collision, and the
    split adds up to SUMO's total."""
    cfg = load_config("a3c_four_phase_heavy_left", {"env.time_to_teleport": 30, "scenario.episode_seconds": 300,
                                                    "env.max_red": 0, "env.observation": "vector"})
    with make(cfg) as env:
        _, infos = run_episode(env, [0] * 1000, seed=0)
    ep = infos[-1]["episode_metrics"]
    assert ep["teleports_blocked"] > 0 and ep["collisions"] == 0
    assert ep["teleports"] == ep["teleports_blocked"] + ep["collisions"]
