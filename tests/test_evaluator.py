"""The evaluator process (dist_tlc/evaluator.py) and the learner's requests to it: the learner sends
the evaluator one parameter snapshot per epoch on its own channel, repeats it until answered, and
actors never receive it. A pool of evaluators is in test_evaluator_pool.py."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import torch

from dist_tlc.config import load_config
from dist_tlc.evaluator import EVALUATOR_ID
from dist_tlc.rundir import RunDir
from dist_tlc.transport import InProcHub, Message
from dist_tlc.wiring import make_learner

SMOKE = Path(__file__).resolve().parent.parent / "configs" / "smoke.toml"
pytestmark = pytest.mark.sumo


def _episode(seq: int) -> Message:
    return Message("episode", "run-x", 0, 0, meta={"seq": seq, "incarnation": 1, "episode_index": seq - 1,
                                                    "mean_waiting_time": 1.0, "mean_queue": 0.5,
                                                    "mean_reward": -0.1})


def test_one_snapshot_per_epoch_on_the_evaluator_channel(tmp_path):
    cfg = load_config(SMOKE, {"train.eval_every_episodes": 3})
    hub = InProcHub("run-x")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "r"), "run-x", echo=False)
    actor, evaluator = hub.actor_side(0), hub.actor_side(EVALUATOR_ID, channel="evaluator")
    for seq in (1, 2):
        learner.handle(_episode(seq))
    assert evaluator.poll_params() is None  # no epoch has ended
    learner.handle(_episode(3))
    request = evaluator.poll_params()
    assert request is not None and request.meta["eval_epoch"] == 1 and request.meta["episodes"] == 3
    assert actor.poll_params() is None  # actors get their own broadcasts, never the request
    snapshot = {k: v.copy() for k, v in request.arrays.items()}

    with torch.no_grad():  # the learner trains on...
        for p in learner.core.model.parameters():
            p.add_(1.0)
    learner.request_eval()
    assert evaluator.poll_params() is None  # ...and does not repeat the request at once
    later = time.monotonic() + learner.EVAL_REPEAT_SECONDS + 0.1
    again = learner.request_eval(now=later) or evaluator.poll_params()
    assert again is not None and again.meta["eval_epoch"] == 1
    for k, v in snapshot.items():  # the same snapshot: parameters as they were when the epoch ended
        np.testing.assert_array_equal(again.arrays[k], v)

    learner.handle(Message("eval", "run-x", EVALUATOR_ID, request.param_version,
                           meta={"seq": 1, "incarnation": 5, "epoch": 1, "rows": []}))
    learner.request_eval(now=later + learner.EVAL_REPEAT_SECONDS + 0.1)
    assert evaluator.poll_params() is None  # answered: no more repeats
    learner.finish()
    assert evaluator.poll_params().meta["stop"]  # the stop broadcast reaches the evaluator too


def test_no_evaluation_no_requests(tmp_path):
    cfg = load_config(SMOKE, {"train.eval_every_episodes": 0})
    hub = InProcHub("run-x")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "r"), "run-x", echo=False)
    evaluator = hub.actor_side(EVALUATOR_ID, channel="evaluator")
    for seq in range(1, 30):
        learner.handle(_episode(seq))
    learner.request_eval(now=time.monotonic() + 100)
    assert evaluator.poll_params() is None


def _evaluator_with_a_request(tmp_path):
    """A learner whose first epoch has ended, and an in-process evaluator on the smoke env with that
    request waiting on its channel: (learner, learner_side, env, evaluator)."""
    from dist_tlc.env import make_signal_env
    from dist_tlc.evaluator import Evaluator
    from dist_tlc.policy import build_policy
    from dist_tlc.wiring import env_specs

    cfg = load_config(SMOKE, {"train.eval_every_episodes": 1, "train.eval_episodes": 1})
    hub = InProcHub("run-x")
    learner_side = hub.learner_side()
    learner = make_learner(cfg, learner_side, RunDir(tmp_path / "r"), "run-x", echo=False)
    side = hub.actor_side(EVALUATOR_ID, channel="evaluator")
    learner.handle(_episode(1))  # an epoch ends: the request goes out
    env = make_signal_env(cfg)
    specs = env_specs(env)
    model = build_policy(cfg, specs.observation.shape, specs.n_actions, specs.n_agents)
    return learner, learner_side, env, Evaluator(cfg, model, env, side, "run-x")


def test_an_evaluator_told_to_stop_abandons_its_evaluation_between_decisions(tmp_path):
    """A distributed evaluator's should_stop is "the learner is gone". A network evaluation takes
    minutes, so it is read between decisions too: the evaluator stops inside an episode and sends
    no rows (the soak once had to SIGKILL an evaluator 30 s after its learner died)."""
    _, learner_side, env, evaluator = _evaluator_with_a_request(tmp_path)
    calls, acts = [], []
    net = getattr(env, "network", env)  # what run_episodes steps
    step = net.step
    net.step = lambda *a: acts.append(1) or step(*a)

    def should_stop() -> bool:  # False for the loop's first look and after the first 5 decisions
        calls.append(1)
        return len(calls) > 6

    try:
        evaluator.run(should_stop=should_stop)
    finally:
        env.close()
    assert len(calls) == 7 and len(acts) == 6  # stopped after the 6th of the episode's 40 decisions
    kinds = []
    while (msg := learner_side.recv(0)) is not None:
        kinds.append(msg.kind)
    assert "eval" not in kinds  # the abandoned evaluation sent nothing


def test_an_evaluator_that_hears_the_stop_inside_an_episode_abandons_it(tmp_path):
    """The learner's stop broadcast is read between decisions too (Evaluator.run): the evaluator
    ends inside the episode instead of finishing it first, and sends no rows. A repeat of the
    request being evaluated is not taken as a new one."""
    learner, learner_side, env, evaluator = _evaluator_with_a_request(tmp_path)
    acts = []
    net = getattr(env, "network", env)
    step = net.step

    def counted(*a):
        acts.append(1)
        if len(acts) == 3:  # the request again (the learner repeats it while unanswered)
            learner.request_eval(now=time.monotonic() + learner.EVAL_REPEAT_SECONDS + 0.1)
        if len(acts) == 6:  # and then the run ends
            learner.finish()
        return step(*a)
    net.step = counted
    try:
        evaluator.run()
    finally:
        env.close()
    assert len(acts) == 6  # of the episode's 40 decisions: the stop was read before the 7th
    assert evaluator.stopped and evaluator.pending is None  # the repeat of epoch 1 was not queued
    kinds = []
    while (msg := learner_side.recv(0)) is not None:
        kinds.append(msg.kind)
    assert "eval" not in kinds
