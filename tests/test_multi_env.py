"""More than one simulation in a process (issue 24): the first env holds libsumo, every env made while
it is open runs its own `sumo` over TraCI. Gymnasium's SyncVectorEnv, PettingZoo's API test beside
an open single-agent env, the same episode on both backends side by side, and the slot's lifecycle.
(check_env with its defaults, which makes a second env: tests/test_gymnasium.py; the same episode
in fresh processes, libsumo / use_traci / a TraCI fallback: tests/test_watch.py.) Real SUMO."""
from __future__ import annotations

import logging

import gymnasium
import numpy as np
import pytest

import dist_tlc  # noqa: F401  (registers dist_tlc/Paper-v0)
from dist_tlc.env import network_env, session

pytestmark = pytest.mark.sumo


@pytest.fixture(autouse=True)
def _slot_is_free_after_each_test():
    assert network_env._owner is None, "an earlier test left an env open"
    yield
    assert network_env._owner is None, "this test left its env open"


def paper(**kw):
    return gymnasium.make("dist_tlc/Paper-v0", observation="vector", episode_seconds=kw.pop("episode_seconds", 60),
                          **kw)


def backend(env) -> str:
    return "libsumo" if env.unwrapped.network._sumo is network_env.libsumo else "traci"


def run(env, seed: int, actions: list[int]) -> tuple[list[np.ndarray], list[float], dict]:
    obs, info = env.reset(seed=seed)
    seen, rewards = [obs], []
    for a in actions:
        obs, r, _, trunc, info = env.step(a)
        seen.append(obs)
        rewards.append(r)
        if trunc:
            break
    return seen, rewards, info


def test_a_second_env_runs_over_traci_and_closing_the_first_frees_libsumo(caplog, monkeypatch):
    monkeypatch.setattr(session, "_said_traci", False)  # as in a fresh process
    first = paper()
    try:
        with caplog.at_level(logging.WARNING, logger="dist_tlc.env"):
            second, third = paper(), paper()
        try:
            assert [backend(e) for e in (first, second, third)] == ["libsumo", "traci", "traci"]
            lines = [r.getMessage() for r in caplog.records if "over TraCI" in r.getMessage()]
            assert len(lines) == 1 and "slower" in lines[0], "one line, once per process"
            process = second.unwrapped.network._sumo._process
            assert process.poll() is None
        finally:
            second.close()
            third.close()
        assert process.poll() == 0, "close() ends the TraCI env's own sumo"
    finally:
        first.close()
    again = paper()  # libsumo is free again: the next env takes it
    try:
        assert backend(again) == "libsumo"
    finally:
        again.close()


def test_the_same_seed_gives_the_same_episode_on_libsumo_and_over_traci_side_by_side():
    fast, socket = paper(episode_seconds=100), paper(episode_seconds=100)
    try:
        assert (backend(fast), backend(socket)) == ("libsumo", "traci")
        actions = [int(a) for a in np.random.default_rng(1).integers(0, fast.action_space.n, 40)]
        # interleaved, one decision of each at a time: neither simulation sees the other's calls
        fast.reset(seed=11)
        socket.reset(seed=11)
        for a in actions:
            f, s = fast.step(a), socket.step(a)
            assert np.array_equal(f[0], s[0]) and f[1] == s[1] and f[3] == s[3]
            if f[3]:
                break
        assert f[3], "the episode ended within the actions"
        assert f[4]["episode_metrics"]["vehicles_finished"] > 0
        assert f[4]["episode_metrics"] == s[4]["episode_metrics"]
    finally:
        fast.close()
        socket.close()


def test_sync_vector_env_of_two_steps_in_lockstep_like_two_envs_one_after_the_other():
    seeds, steps = [3, 4], 10
    actions = np.random.default_rng(0).integers(0, 2, (steps, 2))
    vec = gymnasium.vector.SyncVectorEnv([paper, paper])
    try:
        assert [backend(e) for e in vec.envs] == ["libsumo", "traci"]
        obs, _ = vec.reset(seed=seeds)
        together, rewards = [obs], []
        for a in actions:
            obs, r, term, trunc, _ = vec.step(a)
            assert not (term.any() or trunc.any())
            together.append(obs)
            rewards.append(r)
    finally:
        vec.close()
    assert vec.envs[1].unwrapped.network._sumo._process.poll() == 0
    for i, seed in enumerate(seeds):
        env = paper()  # alone: libsumo
        try:
            alone, alone_rewards, _ = run(env, seed, [int(a) for a in actions[:, i]])
        finally:
            env.close()
        assert np.array_equal(np.stack(alone), np.stack(together)[:, i])
        assert np.array_equal(alone_rewards, np.stack(rewards)[:, i])
    assert not np.array_equal(together[-1][0], together[-1][1]), "two seeds, two different episodes"


def test_pettingzoos_api_test_beside_an_open_single_agent_env():
    from pettingzoo.test import parallel_api_test

    from dist_tlc.config import load_config
    from dist_tlc.env.pettingzoo_env import parallel_env
    actions = [0, 1] * 6
    env = paper()
    try:
        reference, _, _ = run(env, 2, actions)
    finally:
        env.close()
    single = paper()
    try:
        mine = [single.reset(seed=2)[0]] + [single.step(a)[0] for a in actions[:6]]
        network = parallel_env(load_config("configs/grid2x2_baselines.toml", {"scenario.episode_seconds": 60}))
        try:
            assert network.network._sumo is not network_env.libsumo
            parallel_api_test(network, num_cycles=20)
        finally:
            network.close()
        mine += [single.step(a)[0] for a in actions[6:]]  # the single env went on untouched
    finally:
        single.close()
    assert np.array_equal(np.stack(mine), np.stack(reference))


def test_a_traci_envs_logs_and_tripinfo_are_complete_at_close_as_libsumos_are(tmp_path):
    from dist_tlc.config import load_config
    from dist_tlc.env import make_network_env
    cfg = load_config("configs/smoke.toml", {"scenario.episode_seconds": 60})
    envs = [make_network_env(cfg, sumo_log_dir=tmp_path / f"log{i}", tripinfo_dir=tmp_path / f"trip{i}")
            for i in range(2)]
    try:
        assert envs[1]._sumo is not network_env.libsumo
        for env in envs:
            env.reset(seed=8)
            while "episode_metrics" not in env.step(np.zeros(1, np.int64))[4]:
                pass
    finally:
        for env in envs:
            env.close()

    def trips(i: int) -> str:
        text = (tmp_path / f"trip{i}" / "seed8.xml").read_text()
        return text[text.index("<tripinfos"):]  # after the header, which names each file and the backend
    assert trips(0).count("<tripinfo ") > 0 and trips(1) == trips(0)
    assert "Simulation ended at time" in (tmp_path / "log1" / "seed8.log").read_text()


def test_a_traci_env_whose_sumo_cannot_start_is_one_clear_error_and_leaves_no_process(monkeypatch):
    import subprocess
    import time

    from dist_tlc.env import SimulationError
    started = []
    real_popen = subprocess.Popen

    def popen(*a, **kw):
        started.append(real_popen(*a, **kw))
        return started[-1]
    holder = paper()
    try:
        args = network_env.NetworkEnv._sumo_args
        monkeypatch.setattr(network_env.NetworkEnv, "_sumo_args", lambda *a, **kw: args(*a, **kw) + ["--no-such", "1"])
        monkeypatch.setattr(subprocess, "Popen", popen)
        t = time.perf_counter()
        with pytest.raises(SimulationError, match="SUMO could not load"):
            paper()
        assert time.perf_counter() - t < 10, "no minute of retries"
        assert len(started) == 1 and started[0].poll() is not None, "one sumo, started once, gone"
    finally:
        holder.close()
