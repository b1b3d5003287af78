"""A3C end to end: debug mode against a hand-run loss, the 2-worker distributed run, resume."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import float32_mismatch

from dist_tlc.config import load_config
from dist_tlc.policy import build_policy
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.wiring import run_debug

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
pytestmark = pytest.mark.sumo


def smoke_cfg(tmp_path: Path, **overrides):
    base = {"train.algo": "a3c", "train.runs_dir": str(tmp_path), "train.eval_every_episodes": 0,
            "train.log_every_seconds": 60.0, "a3c.rollout_steps": 8, "a3c.lr": 1e-3}
    base.update(overrides)
    return load_config(SMOKE, base)


def _hand_gradients(cfg, ro, bootstrap, gamma=0.9, policy_coef=1.0, value_coef=0.5, entropy_coef=0.02,
                    entropy_sign=-1.0):
    """The A3C loss of one rollout written out by hand; returns (gradients by name, model)."""
    torch.manual_seed(cfg.train.seed)  # the learner's model is the first thing built after seeding
    model = build_policy(cfg)
    # returns by hand: R_t = r_t + gamma R_{t+1}, R_8 = V(s_8)
    returns, running = [], bootstrap
    for r in reversed(ro["rewards"]):
        running = r + gamma * running
        returns.append(running)
    returns = torch.tensor(returns[::-1])
    logits, values = model(ro["obs"])
    logp = torch.log_softmax(logits, 1)
    adv = returns - values.detach()
    policy_loss = -(logp[torch.arange(8), ro["actions"]] * adv).mean()
    value_loss = 0.5 * ((returns - values) ** 2).mean()
    entropy = -(logp.exp() * logp).sum(1).mean()
    loss = policy_coef * policy_loss + value_coef * value_loss + entropy_sign * entropy_coef * entropy
    loss.backward()
    return {n: p.grad.clone() for n, p in model.named_parameters()}, model


def test_debug_first_update_matches_hand_computed_loss(tmp_path):
    cfg = smoke_cfg(tmp_path, **{"train.max_steps": 8, "a3c.gamma": 0.9, "a3c.entropy_coef": 0.02,
                                 "a3c.value_coef": 0.5, "a3c.max_grad_norm": 1e9})
    learner = run_debug(cfg, RunDir(tmp_path / "run"), echo=False)
    assert learner.core.updates == 1
    ro = learner.debug_actor.core.last_rollout
    assert len(ro["actions"]) == 8 and not ro["ended"]

    torch.manual_seed(cfg.train.seed)
    with torch.no_grad():
        bootstrap = float(build_policy(cfg)(torch.from_numpy(ro["last_obs"][None]))[1][0])
    assert bootstrap == pytest.approx(ro["bootstrap"], rel=1e-5, abs=1e-6)
    applied = {n: p.grad for n, p in learner.core.model.named_parameters()}  # what the learner applied
    hand, model = _hand_gradients(cfg, ro, bootstrap)
    for name, g in hand.items():  # equal up to float32 summation-order noise (helpers.float32_mismatch)
        assert float32_mismatch(applied[name], g) <= 1.0, (name, float32_mismatch(applied[name], g))
    # ... and that tolerance still tells a wrong loss apart: a sign flipped, a coefficient 1% off. (A 1%
    # change of the 0.02 entropy weight is not among them: at a near-uniform first policy it moves the
    # gradient by ~200 eps, inside any tolerance a different CPU needs; its sign flip is caught.)
    for wrong in ({"entropy_sign": 1.0}, {"value_coef": 0.505}, {"policy_coef": 1.01}, {"value_coef": -0.5},
                  {"gamma": 0.909}):
        bad, _ = _hand_gradients(cfg, ro, bootstrap, **wrong)
        worst = max(float32_mismatch(applied[n], g) for n, g in bad.items())
        assert worst > 10.0, (wrong, worst)
    # Adam's first step is lr * g / (|g| + eps): it amplifies float noise in near-zero gradients, so the
    # parameter check applies the learner's gradient to the initial weights by hand
    for name, p in model.named_parameters():
        p.grad = applied[name].clone()
    from dist_tlc.algos.core import make_adam
    opt = make_adam(model.parameters(), 1e-3)  # the learner's optimizer (fused where available)
    opt.step()
    for (name, want), got in zip(model.state_dict().items(), learner.core.model.state_dict().values()):
        assert torch.allclose(want, got, atol=1e-7), name


def test_debug_mode_is_deterministic(tmp_path):
    cfg = smoke_cfg(tmp_path, **{"train.max_steps": 48})
    a = run_debug(cfg, RunDir(tmp_path / "a"), echo=False)
    b = run_debug(cfg, RunDir(tmp_path / "b"), echo=False)
    assert a.core.updates == b.core.updates == 6
    for x, y in zip(a.core.model.parameters(), b.core.model.parameters()):
        assert torch.equal(x, y)


def _train(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch" / "train.py"), *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.slow
def test_two_worker_distributed_run(tmp_path):
    run = tmp_path / "dist"
    proc = _train("--config", str(SMOKE), "--workers", "2", "--max-steps", "400", "--run-dir", str(run),
                  "--set", "train.algo='a3c'", "--set", "a3c.rollout_steps=8", "--set", "train.checkpoint_every=10",
                  "--set", "train.eval_every_episodes=2", "--set", "train.log_every_seconds=1.0")
    assert proc.returncode == 0, proc.stderr[-3000:]
    rd = RunDir(run)
    ckpts = rd.checkpoints()
    assert ckpts, "no checkpoint written"
    state = load_checkpoint(ckpts[-1])
    c = state["counters"]
    assert c["steps"] >= 400 and c["updates"] > 10
    assert set(c["contributions"]) == {"0", "1"}, c["contributions"]  # gradients from both actors applied
    assert all(v > 0 for v in c["contributions"].values())
    metrics = rd.read_rows("metrics")
    assert metrics and {"train/steps", "perf/steps_per_s", "train/staleness_mean", "loss/policy_loss"} <= set(metrics[0])
    assert int(metrics[-1]["train/steps"]) >= 400
    evals = rd.read_rows("eval")
    assert evals and {"epoch", "mean_waiting_time", "mean_queue", "seed"} <= set(evals[0])
    assert (run / "config.toml").is_file()


@pytest.mark.slow
def test_resume_continues_the_step_counter_applies_workers_and_budgets_and_refuses_a_new_seed(tmp_path):
    from dist_tlc.config import load_config as load
    run = tmp_path / "r"
    common = ["--debug", "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0"]
    first = _train("--config", str(SMOKE), "--max-steps", "80", "--run-dir", str(run), *common)
    assert first.returncode == 0, first.stderr[-3000:]
    steps1 = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["steps"]
    assert steps1 >= 80
    refused = _train("--resume", str(run), "--seed", "5", "--max-steps", "32")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "--resume cannot change train.seed (0 -> 5)" in refused.stderr, refused.stderr
    refused = _train("--resume", str(run), "--set", "a3c.lr=0.5")
    assert refused.returncode == 2 and "a3c.lr" in refused.stderr, refused.stderr
    second = _train("--resume", str(run), "--debug", "--workers", "3", "--max-steps", "160",
                    "--set", "train.log_every_seconds=7.0")
    assert second.returncode == 0, second.stderr[-3000:]
    c = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
    assert c["steps"] >= 160 and c["updates"] > 10
    assert "resuming from" in (run / "log.txt").read_text()
    # the resumed segment started from the saved counter, not from zero
    assert c["steps"] - steps1 < 160
    resumed = load(run / "config.toml")  # what the resumed segment ran with, for the next resume
    assert (resumed.train.workers, resumed.train.max_steps, resumed.train.log_every_seconds) == (3, 160, 7.0)
    assert resumed.train.seed == 0


@pytest.mark.slow
def test_resume_without_checkpoint_is_a_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    proc = _train("--resume", str(tmp_path / "empty"))
    assert proc.returncode == 2
    assert "error:" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_a3c_learns_one_axis_demand_better_than_random(tmp_path):
    from learning import train_and_compare
    trained, rand = train_and_compare(tmp_path, "a3c", 600)
    assert trained < 0.5 * rand, (trained, rand)
