"""Training every signal of a network (issue 13): the shared policy, masks, determinism, real learning,
and the 2-worker trainer on the shipped 2x2 grid. Real libsumo throughout."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import netfixtures as nf
from dist_tlc.config import load_config
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.wiring import run_debug

ROOT = Path(__file__).resolve().parent.parent
GRID2 = ROOT / "configs" / "grid2x2_baselines.toml"
pytestmark = pytest.mark.sumo

LEARN = {"env.reward": '"queue"', "env.reward_scale": "0.1", "train.eval_every_episodes": "0",
         "train.log_every_seconds": "600.0", "a3c.lr": "3e-4", "a3c.rollout_steps": "8", "a3c.gamma": "0.9",
         "apex.lr": "3e-4", "apex.min_replay": "100", "apex.capacity": "5000", "apex.n_step": "3", "apex.gamma": "0.9",
         "apex.target_sync_every": "100", "apex.send_every": "8", "apex.double": "true"}


def one_axis_grid(tmp: Path, algo: str, steps: int, **extra: str):
    """A 2x2 grid whose traffic all runs east-west: every signal should keep its E-W green."""
    net = nf.grid(tmp)
    pairs = [("FW00_J00", "J10_FE10"), ("FE10_J10", "J00_FW00"), ("FW01_J01", "J11_FE11"), ("FE11_J11", "J01_FW01")]
    routes = nf.flows(tmp / "ew.rou.xml", pairs, 0.12)
    return load_config(nf.config(tmp, net, routes, **{**LEARN, "scenario.episode_seconds": "300",
                                                      "train.algo": f'"{algo}"', "train.max_steps": str(steps),
                                                      "train.runs_dir": f'"{tmp}"', **extra}))


def mixed_grid(tmp: Path, algo: str, steps: int, **extra: str):
    """2x2 grid whose signals have 4, 2, 2 and 3 greens (tests/test_network_env.py)."""
    net = nf.grid(tmp, drop={"J11": "N"}, incoming=("J00", "J11"))
    entries, exits = nf.fringe_edges(net)
    pairs = [(a, b) for a in entries for b in exits if a.split("_")[0][1:] != b.split("_")[1][1:]]
    routes = nf.flows(tmp / "g.rou.xml", pairs, 0.1 / len(pairs) * len(entries))
    return load_config(nf.config(tmp, net, routes, **{**LEARN, "scenario.episode_seconds": "100",
                                                      "train.algo": f'"{algo}"', "train.max_steps": str(steps),
                                                      "train.runs_dir": f'"{tmp}"', "apex.min_replay": "40", **extra}))


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_every_signal_learns_one_axis_demand_better_than_random(tmp_path, algo):
    from dist_tlc.baselines import Random
    from dist_tlc.env import make_network_env
    from dist_tlc.episodes import run_episodes
    from dist_tlc.policy import GreedyPolicy
    cfg = one_axis_grid(tmp_path, algo, 1200)
    learner = run_debug(cfg, RunDir(tmp_path / "run"), echo=False)
    assert learner.core.updates > 0
    seeds = [1_000_000, 1_000_001]
    with make_network_env(cfg) as env:
        trained = run_episodes(env, GreedyPolicy(learner.core.model), seeds)
        rand = run_episodes(env, Random(0), seeds)
    t, r = (float(np.mean([row["mean_waiting_time"] for row in rows])) for rows in (trained, rand))
    assert t < 0.5 * r, (t, r)
    shares = [s["green_share"] for row in trained for s in row["signals"]]
    assert len(shares) == 8


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_a_shared_policy_never_picks_a_signals_missing_green_and_debug_runs_repeat(tmp_path, algo, monkeypatch):
    from dist_tlc.env import network_env
    picked: list[np.ndarray] = []
    real = network_env.NetworkEnv.step

    def step(self, actions):
        if actions is not None:
            picked.append(np.asarray(actions).copy())
        return real(self, actions)
    monkeypatch.setattr(network_env.NetworkEnv, "step", step)
    runs = []
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        cfg = mixed_grid(tmp_path / name, algo, 120, **{"env.observation": '"camera"', "train.eval_every_episodes": "1",
                                                        "train.eval_episodes": "1"})
        runs.append(run_debug(cfg, RunDir(tmp_path / name / "run"), echo=False))
    greens = np.array([4, 2, 2, 3])
    acts = np.stack(picked)
    assert (acts < greens).all() and (acts >= 0).all()
    assert (acts == 3).any(), "the signal with four greens does use its fourth"
    a, b = runs
    assert a.core.updates == b.core.updates > 0
    for x, y in zip(a.core.model.state_dict().values(), b.core.model.state_dict().values()):
        assert torch.equal(x, y)
    assert a.eval_history and a.eval_history == b.eval_history


def test_the_signal_identity_options_build_what_they_say(tmp_path):
    from dist_tlc.models import IndependentNetworks, SignalEmbedding
    from dist_tlc.policy import build_policy
    cfg = mixed_grid(tmp_path, "a3c", 10, **{"env.observation": '"camera"'})
    shared = build_policy(load_config(cfg.source, {"model.signal_identity": "shared"}))
    emb = build_policy(cfg)
    ind = build_policy(load_config(cfg.source, {"model.signal_identity": "independent"}))
    assert isinstance(emb.torso, SignalEmbedding) and emb.torso.signal.weight.shape == (4, 256)
    assert isinstance(ind, IndependentNetworks) and len(ind.nets) == 4
    n = sum(p.numel() for p in shared.parameters())
    assert sum(p.numel() for p in emb.parameters()) == n + 4 * 256
    assert sum(p.numel() for p in ind.parameters()) == 4 * n
    obs = torch.randint(0, 255, (4, 4, 128, 128), dtype=torch.uint8)
    agent = torch.tensor([0, 1, 2, 3])
    logits, values = ind(obs, agent)  # each row through its own signal's network
    for k in range(4):
        want = ind.nets[k](obs[k:k + 1])
        assert torch.equal(logits[k], want[0][0]) and torch.equal(values[k], want[1][0])
    e_logits, _ = emb(obs, agent)
    s_logits, _ = shared(obs)
    assert e_logits.shape == s_logits.shape == (4, 4)


def test_greedy_policy_takes_the_best_green_a_signal_has():
    from dist_tlc.policy import GreedyPolicy

    class Fixed(torch.nn.Module):
        def __init__(self):
            super().__init__()
            from dist_tlc.models import SNNTorso
            self.torso = SNNTorso(3)

        def forward(self, obs, agent=None):
            return torch.tensor([[0.0, 1.0, 5.0], [0.0, 1.0, 5.0]]), torch.zeros(2)
    mask = np.array([[True, True, True], [True, True, False]])
    acts = GreedyPolicy(Fixed()).act(np.zeros((2, 3), np.float32), {"action_mask": mask})
    assert acts.tolist() == [2, 1], "the second signal has no green 2"


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_two_workers_train_and_evaluate_every_signal_of_the_2x2_grid(tmp_path, algo):
    # 360 steps took ~3 s once the actors ran: the first evaluation came back ~1 s before the
    # budget (measured), and in a full suite one actor once made all 360 before the other's first
    # rollout ({'1'} contributed). The budget now waits for the evaluation, and 960 steps give a
    # late actor ~4 s more to contribute (a start gate for local actors would make it certain).
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(GRID2), "--workers", "2",
                           "--max-steps", "960", "--run-dir", str(run), "--set", f'train.algo="{algo}"',
                           "--set", "train.eval_every_episodes=2", "--set", "train.eval_episodes=1",
                           "--set", "train.final_eval_wait_seconds=120",
                           "--set", "a3c.rollout_steps=8", "--set", "apex.min_replay=50", "--set", "apex.send_every=8",
                           "--set", "train.checkpoint_every=20", "--set", "train.log_every_seconds=1.0"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    c = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
    assert c["steps"] >= 960 and set(c["contributions"]) == {"0", "1"} and c["seq_gaps"] == 0
    evals = RunDir(run).read_rows("eval")
    assert evals, "no evaluation came back"
    signals = json.loads(evals[0]["signals"])
    assert [s["tls_id"] for s in signals] == sorted(s["tls_id"] for s in signals) and len(signals) == 4
    assert float(evals[0]["mean_delay"]) > 0
    metrics = RunDir(run).read_rows("metrics")
    assert "eval/mean_delay" in metrics[0] and "train/mean_delay" in metrics[0]
