"""An episode's metrics from made-up reads (env/metrics.py), without SUMO: each number worked out by
hand from two agents' tallies and SUMO's end-of-episode statistics (the same metrics of real
episodes: tests/test_env.py, tests/test_network_env.py; launch/env_digest.py keeps them fixed)."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.sumo  # metrics.py reads libsumo's constants (nothing here starts SUMO)


def tally():
    from dist_tlc.env.metrics import EpisodeTally
    t = EpisodeTally(n_agents=2, n_actions=3)
    t.add_seconds(np.array([4.0, 0.0]), 5)  # 4 halted vehicle-seconds at agent 0 in a 5 s decision
    t.add_decision(np.array([-1.0, 0.5]), np.array([True, False]), np.array([False, False]), np.array([1, 0]))
    t.add_seconds(np.array([6.0, 2.0]), 5)
    t.add_decision(np.array([-3.0, 0.5]), np.array([True, True]), np.array([True, False]), np.array([2, 0]))
    t.seen |= {(0, "a"), (0, "b"), (1, "b"), (0, "a")}  # b crossed both signals; a was seen twice
    return t


def end(**kw):
    from dist_tlc.env.metrics import EndReads
    trip = {"count": 4.0, "waitingTime": 10.0, "timeLoss": 20.0, "departDelay": 1.5, "duration": 90.0}
    args = dict(trip=trip, teleports=3, blocked=2, collisions=1, now=3600.0 + 1800.0,
                running_waiting=[5.0, 7.0], running_time_loss=[8.0, 12.0], running_depart_delay=[-1.0, 2.0],
                pending_depart_delay=[30.0, -0.5])
    args.update(kw)
    return EndReads(**args)


def test_the_network_metrics_add_finished_running_and_pending_vehicles():
    from dist_tlc.env.metrics import episode_metrics
    m = episode_metrics(tally(), end(), ["A", "B"], [3, 2], begin=3600.0, seed=9)
    assert m["vehicles_finished"] == 4 and m["vehicles_unfinished"] == 2 and m["vehicles_pending"] == 2
    assert m["mean_waiting_time"] == pytest.approx((10.0 * 4 + 5 + 7) / 6)
    assert m["mean_time_loss"] == pytest.approx((20.0 * 4 + 8 + 12) / 6)
    # delay: time loss plus the depart delay (a negative one counts 0), over every vehicle, pending ones too
    assert m["pending_delay_s"] == 30.0
    assert m["mean_delay"] == pytest.approx(((20.0 + 1.5) * 4 + (8 + 0) + (12 + 2) + 30.0) / 8)
    assert m["mean_trip_duration"] == 90.0 and m["throughput_per_hour"] == pytest.approx(4 * 3600 / 1800)
    assert (m["teleports"], m["teleports_blocked"], m["collisions"]) == (3, 2, 1)
    assert m["mean_queue"] == pytest.approx((10.0 + 2.0) / 2 / 10), "the agents' mean, per simulated second"
    assert m["mean_reward"] == pytest.approx((-4.0 + 1.0) / 2 / 2), "the agents' mean, per decision"
    assert (m["switches"], m["forced_switches"], m["decisions"], m["seed"]) == (3, 1, 2, 9)


def test_each_signal_has_its_queue_reward_switches_and_green_shares():
    from dist_tlc.env.metrics import episode_metrics
    a, b = episode_metrics(tally(), end(), ["A", "B"], [3, 2], begin=3600.0, seed=9)["signals"]
    assert a["tls_id"] == "A" and b["tls_id"] == "B"
    assert a["mean_queue"] == 1.0 and b["mean_queue"] == 0.2
    assert a["vehicles"] == 2 and b["vehicles"] == 1
    assert a["delay_per_vehicle"] == 5.0 and b["delay_per_vehicle"] == 2.0, "halted seconds per vehicle seen"
    assert a["mean_reward"] == -2.0 and b["mean_reward"] == 0.5
    assert (a["switches"], a["forced_switches"], b["switches"], b["forced_switches"]) == (2, 1, 1, 0)
    assert a["green_share"] == [0.0, 0.5, 0.5] and b["green_share"] == [1.0, 0.0], "only the signal's own greens"


def test_an_episode_without_vehicles_or_decisions_divides_by_nothing():
    from dist_tlc.env.metrics import EndReads, EpisodeTally, episode_metrics
    m = episode_metrics(EpisodeTally(1, 2), EndReads(trip=dict.fromkeys(("count", "waitingTime", "timeLoss",
                                                                          "departDelay", "duration"), 0.0)),
                        ["A"], [2], begin=0.0, seed=0)
    assert m["mean_waiting_time"] == m["mean_delay"] == m["mean_queue"] == m["mean_reward"] == 0.0
    assert m["throughput_per_hour"] == 0.0 and m["signals"][0]["delay_per_vehicle"] == 0.0
    assert m["signals"][0]["green_share"] == [0.0, 0.0] and m["vehicles_unfinished"] == 0
