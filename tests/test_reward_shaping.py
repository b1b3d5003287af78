"""The rewards the agents are given, from their measures alone (env/rewards.py: agent_rewards and
shape), without SUMO: the pending penalty, the scale and the neighbours' share, and their order.
(The pending vehicles themselves, counted on a real network: tests/test_pending_reward.py.)"""
from __future__ import annotations

import numpy as np
import pytest

from dist_tlc.env.rewards import agent_rewards, shape


def test_each_agent_gets_its_own_reward_of_its_own_measures():
    delay, prev = np.array([10.0, 4.0, 0.0]), np.array([12.0, 3.0, 0.0])
    queue, wait, pressure = np.array([3.0, 1.0, 0.0]), np.array([15.0, 2.5, 0.0]), np.array([-2.0, 4.0, 0.0])
    assert agent_rewards("delay_drop", delay, prev, queue, wait, pressure).tolist() == [2.0, -1.0, 0.0]
    assert agent_rewards("queue", delay, prev, queue, wait, pressure).tolist() == [-3.0, -1.0, 0.0]
    assert agent_rewards("wait_added", delay, prev, queue, wait, pressure).tolist() == [-15.0, -2.5, 0.0]
    assert agent_rewards("pressure", delay, prev, queue, wait, pressure).tolist() == [-2.0, -4.0, 0.0]
    with pytest.raises(ValueError, match="unknown reward"):
        agent_rewards("nope", delay, prev, queue, wait, pressure)


def test_without_weights_the_rewards_are_only_scaled():
    r = np.array([-2.0, 1.0])
    assert shape(r, np.array([5.0, 5.0]), [[1], [0]], scale=0.5).tolist() == [-1.0, 0.5]
    assert shape(r, np.array([5.0, 5.0]), [[1], [0]]).tolist() == [-2.0, 1.0]


def test_the_pending_penalty_comes_before_the_scale_and_the_neighbours_share_after():
    r = np.array([-2.0, 1.0, 0.0])
    pending = np.array([4.0, 0.0, 2.0])
    neighbours = [[1], [0, 2], []]
    out = shape(r, pending, neighbours, pending_weight=0.5, scale=0.1, neighbour_weight=0.25)
    own = (r - 0.5 * pending) * 0.1  # [-0.4, 0.1, -0.1]
    assert out == pytest.approx([own[0] + 0.25 * own[1], own[1] + 0.25 * (own[0] + own[2]), own[2]])


def test_one_agent_has_no_neighbours_share():
    assert shape(np.array([3.0]), np.zeros(1), [[0]], neighbour_weight=1.0).tolist() == [3.0]
