"""Baseline controllers: their rules on a fake env (no SUMO), the spec registry, and real episodes."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from dist_tlc import episodes as registry
from dist_tlc.baselines import Actuated, Controller, FixedTime, MaxPressure, NetworkProgram, Random
from dist_tlc.config import Config, load_config
from dist_tlc.episodes import make_controller, register_controller, registered_controllers


def fake_env(n_actions=2, delta_t=5):
    return SimpleNamespace(n_actions=n_actions, cfg=SimpleNamespace(delta_t=delta_t), greens=["G"] * n_actions)


def drive(controller, steps, n_actions=2, delta_t=5, accept=lambda t, a: True):
    """Play the env's side: info['green'] follows the request unless `accept` refuses it."""
    controller.reset(fake_env(n_actions, delta_t))
    green, out = 0, []
    for t in range(steps):
        a = controller.act(None, {"green": green, "action_pressures": np.zeros(n_actions)})
        out.append(a)
        if a != green and accept(t, a):
            green = a
    return out


def test_fixed_time_holds_each_green_for_its_seconds_in_program_order():
    assert drive(FixedTime(30), 20) == [0] * 6 + [1] * 6 + [0] * 6 + [1] * 2
    assert drive(FixedTime(12), 8, n_actions=3) == [0, 0, 1, 1, 2, 2, 0, 0], "12 s at delta_t 5 rounds to 2 steps"
    assert drive(FixedTime(1), 4) == [0, 1, 0, 1], "at least one step per green"
    assert drive(FixedTime(20), 6, delta_t=10) == [0, 0, 1, 1, 0, 0]


def test_fixed_time_waits_for_a_held_back_switch():
    # the env refuses the first two requests of green 1 (min_green): those steps do not count as green 1
    refused = {6, 7}
    out = drive(FixedTime(30), 16, accept=lambda t, a: t not in refused)
    assert out == [0] * 6 + [1] * 8 + [0] * 2


def test_fixed_time_rejects_nonpositive_green():
    with pytest.raises(ValueError):
        FixedTime(0)


def test_max_pressure_picks_the_largest_and_keeps_the_current_green_on_ties():
    mp = MaxPressure()
    mp.reset(fake_env(3))
    assert mp.act(None, {"green": 0, "action_pressures": np.array([1.0, 4.0, 2.0])}) == 1
    assert mp.act(None, {"green": 2, "action_pressures": np.array([4.0, 1.0, 4.0])}) == 2, "tie: keep"
    assert mp.act(None, {"green": 1, "action_pressures": np.array([4.0, 1.0, 4.0])}) == 0, "tie elsewhere: first"
    assert mp.act(None, {"green": 0, "action_pressures": np.array([-3.0, -1.0, -2.0])}) == 1


def test_random_is_uniform_and_reproducible():
    a = drive(Random(3), 2000, n_actions=4)
    assert a == drive(Random(3), 2000, n_actions=4)
    assert a != drive(Random(4), 2000, n_actions=4)
    counts = np.bincount(a, minlength=4)
    assert counts.min() > 400, counts  # 500 expected each; 5 sigma is ~97


def test_max_pressure_restricted_to_some_greens_never_picks_another():
    c = MaxPressure((0, 2))
    c.reset(fake_env(4))
    assert c.act(None, {"action_pressures": [1.0, 9.0, 2.0, 9.0], "green": 0}) == 2, "1 and 3 are never chosen"
    assert c.act(None, {"action_pressures": [1.0, 9.0, 1.0, 9.0], "green": 1}) == 0, "leaves a green it may not hold"
    assert MaxPressure().act(None, {"action_pressures": [1.0, 9.0, 2.0, 9.0], "green": 0}) == 1
    with pytest.raises(ValueError, match="green phases 0..1"):
        MaxPressure((0, 2)).reset(fake_env(2))


def test_actuated_leaves_the_signal_to_sumo():
    c = Actuated()
    c.reset(fake_env())
    assert c.program == "actuated" and c.act(None, {}) is None


def test_make_controller_specs():
    cfg = Config()
    for spec, cls, program in [("fixed-time", FixedTime, "agent"), ("actuated", Actuated, "actuated"),
                               ("network-program", NetworkProgram, "network"),
                               ("max-pressure", MaxPressure, "agent"), ("random", Random, "agent")]:
        c = make_controller(spec, cfg)
        assert isinstance(c, cls) and isinstance(c, Controller) and c.program == program and c.name == spec
    assert make_controller("fixed-time:20", cfg).green_seconds == 20.0
    assert make_controller("fixed-time:20", cfg).name == "fixed-time:20"
    assert make_controller("random:9", cfg).seed == 9
    assert make_controller("max-pressure:2+0", cfg).greens == (0, 2)
    assert make_controller("max-pressure:2+0", cfg).name == "max-pressure:0+2"
    assert make_controller("random", load_config(None, {"train.seed": 5})).seed == 5


@pytest.mark.parametrize("spec, message", [
    ("greedy", "unknown controller 'greedy'.*fixed-time.*max-pressure"),
    ("fixed-time:soon", "not a number"),
    ("random:1.5", "not an integer"),
    ("actuated:3", "takes no argument"),
    ("max-pressure:1", "at least two green phases"),
    ("max-pressure:0+x", "not an integer"),
])
def test_bad_specs_raise_value_error(spec, message):
    with pytest.raises(ValueError, match=message):
        make_controller(spec, Config())


def test_checkpoint_controller_is_registered_and_replaceable_only_explicitly(monkeypatch):
    with pytest.raises(FileNotFoundError, match="no such file or run directory"):
        make_controller("checkpoint:runs/x/model.pt", Config())
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    seen = {}

    def factory(arg, cfg):
        seen["arg"] = arg
        return MaxPressure()
    with pytest.raises(ValueError, match="already registered"):  # the real one is no placeholder
        register_controller("checkpoint", factory)
    register_controller("checkpoint", factory, replace=True)
    assert isinstance(make_controller("checkpoint:runs/x/model.pt", Config()), MaxPressure)
    assert seen["arg"] == "runs/x/model.pt"
    assert "checkpoint:PATH" in registered_controllers(), "the replacement keeps the usage text"
    register_controller("my-plugin", lambda arg, cfg: Actuated(), usage="my-plugin:KNOB")
    assert "my-plugin:KNOB" in registered_controllers()
    with pytest.raises(ValueError, match="my-plugin:KNOB"):
        make_controller("nope", Config())
    with pytest.raises(ValueError, match="without ':'"):
        register_controller("a:b", factory)


# ------------------------------------------------------------------ real episodes
@pytest.mark.sumo
@pytest.mark.parametrize("spec", ["fixed-time", "actuated", "network-program", "max-pressure", "random"])
def test_one_short_episode_of_each_baseline(spec):
    from dist_tlc.episodes import evaluate

    cfg = load_config(None, {"scenario.episode_seconds": 200, "env.observation": "vector"})
    (row,) = evaluate(cfg, spec, episodes=1, seed=3)
    assert row["controller"] == spec and row["seed"] == 3 and row["decisions"] == 40
    assert row["vehicles_finished"] > 20 and row["teleports"] == 0
    if spec == "fixed-time":
        assert row["switches"] == 6, "6 steps per green: switches at decisions 7, 13, ..., 37"
    if spec == "network-program":
        assert row["switches"] == 4, "the paper net's own plan: a new green every 45 s"


@pytest.mark.sumo
def test_adaptive_baselines_wait_less_than_fixed_time_on_the_paper_scenario():
    """Paper scenario (0.1 veh/s per direction), 4 seeds of 1000 s: actuated and max-pressure beat
    the 30 s fixed-time split (measured: fixed-time ~9.0 s, max-pressure ~5.0 s, actuated ~3.8 s)."""
    from dist_tlc.episodes import evaluate, summarize

    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "paper_baselines.toml")
    wait = {spec: summarize(evaluate(cfg, spec, episodes=4, seed=cfg.train.eval_seed))["mean_waiting_time"][0]
            for spec in ("fixed-time", "max-pressure", "actuated")}
    assert wait["max-pressure"] < wait["fixed-time"], wait
    assert wait["actuated"] < wait["fixed-time"], wait
