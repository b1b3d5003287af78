"""An actor process (Actor.run) reads the learner's stop inside a rollout, not only between two:
the rollout is abandoned unsent and the actor ends within a decision or two. The broadcast it takes
from the socket meanwhile is held, never loaded mid-rollout, and the next sync uses it."""
from __future__ import annotations

from pathlib import Path

import pytest

from dist_tlc import actor as actor_module
from dist_tlc.config import load_config
from dist_tlc.rundir import RunDir
from dist_tlc.transport import InProcHub
from dist_tlc.wiring import make_actor, make_learner

SMOKE = Path(__file__).resolve().parent.parent / "configs" / "smoke.toml"
pytestmark = pytest.mark.sumo


def _pair(tmp_path, algo: str):
    cfg = load_config(SMOKE, {"train.algo": algo, "a3c.rollout_steps": 40, "apex.send_every": 40,
                              "train.eval_every_episodes": 0, "train.log_every_seconds": 600.0,
                              "train.tensorboard": False, "env.observation": "vector"})
    hub = InProcHub("run-x")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "r"), "run-x", echo=False)
    actor = make_actor(cfg, 0, hub.actor_side(0), "run-x", n_actors=1)
    return hub, learner, actor


def _kinds(hub: InProcHub) -> list[str]:
    side, kinds = hub.learner_side(), []
    while (msg := side.recv(0)) is not None:
        kinds.append(msg.kind)
    return kinds


@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_the_stop_inside_a_rollout_abandons_it(tmp_path, monkeypatch, algo):
    monkeypatch.setattr(actor_module, "STOP_POLL_SECONDS", 0.0)  # look before every decision
    hub, learner, actor = _pair(tmp_path, algo)
    acts = []
    step = actor.runner.env.step

    def counted(a):
        acts.append(1)
        if len(acts) == 5:  # the learner ends its run in the middle of the 40-decision rollout
            learner.finish()
        return step(a)
    actor.runner.env.step = counted
    try:
        learner.publish(force=True)
        actor.run()
    finally:
        actor.runner.env.close()
    assert actor.stopped and len(acts) == 5  # read before the 6th decision
    kinds = _kinds(hub)
    assert kinds and set(kinds) == {"heartbeat"}  # no gradient or transitions: the rollout went unsent


def test_a_broadcast_taken_inside_a_rollout_is_used_by_the_next_sync_not_mid_rollout(tmp_path, monkeypatch):
    monkeypatch.setattr(actor_module, "STOP_POLL_SECONDS", 0.0)
    hub, learner, actor = _pair(tmp_path, "a3c")
    versions = []
    step = actor.runner.env.step

    def counted(a):
        versions.append(actor.param_version)
        if len(versions) == 5:  # a new version is published mid-rollout, and taken by the next look
            learner.core.updates += 1
            learner.publish(force=True)
        return step(a)
    actor.runner.env.step = counted
    stops = iter([False] * 200 + [True])
    actor._should_stop = lambda: next(stops)
    actor.runner.interrupt = actor._stop_due  # what run() sets
    try:
        learner.publish(force=True)
        actor.sync_params()
        assert actor.param_version == 0
        actor.step()  # one 40-decision rollout, acting with version 0 throughout
        assert versions == [0] * 40
        assert actor.transport.poll_params() is None  # the look took the broadcast off the socket...
        assert actor.sync_params() and actor.param_version == 1  # ...and held it for this sync
    finally:
        actor.runner.env.close()
