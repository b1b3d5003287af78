"""Surfaces shared by both algorithms: checkpoint controllers, SNN models, replay resume, capacity check."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from dist_tlc.config import ConfigError, load_config
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.wiring import make_learner, run_debug

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
QUIET = {"train.eval_every_episodes": 0, "train.log_every_seconds": 600.0}
APEX = {"train.algo": "apex", "apex.min_replay": 30, "apex.capacity": 1000, "apex.batch_size": 8,
        "apex.send_every": 8, **QUIET}


@pytest.mark.sumo
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_snn_on_vector_observations_trains_in_debug_mode(tmp_path, algo):
    extra = APEX if algo == "apex" else {"train.algo": "a3c", "a3c.rollout_steps": 8, **QUIET}
    cfg = load_config(SMOKE, {**extra, "env.observation": "vector", "train.max_steps": 80,
                              "train.runs_dir": str(tmp_path)})
    learner = run_debug(cfg, RunDir(tmp_path / "run"), echo=False)
    assert learner.core.updates > 0
    first = next(learner.core.model.parameters())
    assert first.shape == (64, 4 + 2)  # SNN: 4 incoming lanes + one-hot of 2 phases -> 64 hidden


@pytest.mark.slow
@pytest.mark.sumo
def test_evaluate_takes_a_checkpoint_controller(tmp_path, capsys):
    import torch

    from dist_tlc.commands.evaluate import main as evaluate
    cfg = load_config(SMOKE, {"train.algo": "a3c", "a3c.rollout_steps": 8, "train.max_steps": 16,
                              "train.runs_dir": str(tmp_path), **QUIET})
    run = tmp_path / "run"
    rd = RunDir(run)
    rd.write_config(cfg)
    run_debug(cfg, rd, echo=False)
    out = tmp_path / "rows.json"
    # the evaluation config observes with vectors; the checkpoint brings its camera settings. The
    # command in this process (launch/evaluate.py is its wrapper, tests/test_one_way.py): a checkpoint
    # sets one torch thread, given back after
    threads = torch.get_num_threads()
    try:
        rc = evaluate(["--config", str(SMOKE), "--set", 'env.observation="vector"', "--controller", f"checkpoint:{run}",
                       "--controller", "fixed-time", "--episodes", "1", "--json", str(out)])
    finally:
        torch.set_num_threads(threads)
    assert rc == 0, capsys.readouterr().err[-2000:]
    rows = json.loads(out.read_text())
    names = {r["controller"] for r in rows}
    assert "fixed-time" in names and any(n.startswith("a3c-camera@") for n in names)
    assert all(r["decisions"] == 40 for r in rows)


def test_checkpoint_controller_errors_are_clear(tmp_path):
    from dist_tlc.policy import CheckpointController
    cfg = load_config(SMOKE)
    with pytest.raises(FileNotFoundError, match="no such file or run directory"):
        CheckpointController(str(tmp_path / "nope.pt"), cfg)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no readable checkpoint"):
        CheckpointController(str(tmp_path / "empty"), cfg)


def test_replay_capacity_beyond_memory_is_refused(tmp_path):
    cfg = load_config(SMOKE, {**APEX, "apex.capacity": 50_000_000, "apex.min_replay": 10})
    with pytest.raises(ConfigError, match="apex.capacity"):
        make_learner(cfg, transport=None, rundir=RunDir(tmp_path / "r"), run_id="x", echo=False)


@pytest.mark.sumo
def test_apex_resume_restores_replay_when_configured(tmp_path):
    cfg = load_config(SMOKE, {**APEX, "apex.save_replay": True, "train.max_steps": 64,
                              "train.runs_dir": str(tmp_path)})
    rd = RunDir(tmp_path / "run")
    rd.write_config(cfg)
    first = run_debug(cfg, rd, echo=False)
    size = len(first.core.replay)
    assert size >= 40
    state, _ = rd.load_latest_checkpoint()
    assert "replay" in state and state["counters"]["steps"] >= 64
    cfg.train.max_steps = 96
    second = run_debug(cfg, rd, resume=state, echo=False)
    assert second.steps >= 96
    assert len(second.core.replay) > size  # started from the saved contents, then grew
    assert second.core.updates > first.core.updates


def test_replay_ratio_cap_limits_learner_updates_per_transition():
    import numpy as np
    import torch

    from dist_tlc.algos.apex import ApexLearnerCore
    from dist_tlc.observations import make_observation
    from dist_tlc.policy import build_policy
    from dist_tlc.transport import Message
    cfg = load_config(SMOKE, {**APEX, "env.observation": "vector", "apex.max_replay_ratio": 1.0,
                              "apex.min_replay": 10})
    from dist_tlc.algos.core import SignalSpecs
    observation = make_observation(cfg.env, 4, 2)  # 4 lanes + 2 phases: (6,)
    specs = SignalSpecs(observation, np.ones((1, 2), bool))
    core = ApexLearnerCore(cfg, build_policy(cfg, observation.shape, 2, 1), specs, torch.device("cpu"))
    rng = np.random.default_rng(0)
    serials = np.arange(40, dtype=np.int64)
    refs = serials[:, None]
    arrays = {"frame_serials": serials, "frames": rng.random((40, 6)).astype(np.float32),
              "obs_refs": refs[:-1], "next_obs_refs": refs[1:], "actions": rng.integers(0, 2, 39),
              "returns": rng.random(39).astype(np.float32), "discounts": np.full(39, 0.9, np.float32),
              "dones": np.zeros(39, bool), "priorities": np.ones(39, np.float32)}
    assert core.on_message(Message("transitions", "r", 0, 0, arrays=arrays)) is None
    assert core.inserted == 39
    done = 0
    while core.update():
        done += 1
    assert done == 39 // 8  # batch 8, at most 1 sample per received transition
