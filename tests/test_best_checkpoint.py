"""checkpoints/best.pt: the parameters the evaluator scored best, not the learner's newer ones."""
from __future__ import annotations

import json

import pytest

from dist_tlc.config import load_config
from dist_tlc.episodes import evaluate, make_controller
from dist_tlc.host import read_csv
from dist_tlc.rundir import RunDir
from dist_tlc.wiring import run_debug

pytestmark = pytest.mark.sumo


@pytest.mark.slow
def test_best_pt_holds_the_evaluated_parameters_that_scored_best(tmp_path):
    cfg = load_config("smoke", {"train.algo": "a3c", "train.runs_dir": str(tmp_path), "train.eval_every_episodes": 1,
                                "train.eval_episodes": 1, "train.max_steps": 320, "train.log_every_seconds": 60.0,
                                "a3c.rollout_steps": 8, "a3c.lr": 3e-3, "train.best_metric": "mean_waiting_time"})
    rundir = RunDir(tmp_path / "run")
    rundir.write_config(cfg)
    run_debug(cfg, rundir, echo=False)
    evals = read_csv(rundir.path / "eval.csv")
    scores = {int(r["epoch"]): float(r["mean_waiting_time"]) for r in evals}
    assert len(set(scores.values())) > 1, f"the policy never changed, the test shows nothing: {scores}"
    best = json.loads((rundir.path / "checkpoints" / "best.json").read_text())
    first_best = min(scores, key=lambda e: (scores[e], e))  # the earliest epoch reaching the minimum
    assert (best["epoch"], best["metric"]) == (first_best, "mean_waiting_time")
    assert best["value"] == pytest.approx(scores[first_best], rel=1e-5)
    assert best["param_version"] == int(next(r for r in evals if int(r["epoch"]) == first_best)["param_version"])
    # the greedy policy of best.pt, run again on the evaluation seed, scores exactly what the evaluator saw
    again = evaluate(cfg, make_controller(f"checkpoint:{rundir.path / 'checkpoints' / 'best.pt'}", cfg), 1,
                     cfg.train.eval_seed)
    assert again[0]["mean_waiting_time"] == pytest.approx(best["value"], rel=1e-9)
    assert again[0]["controller"] == f"a3c-camera@best{first_best}"
    # --resume never starts from best.pt
    assert all(p.name.startswith("ckpt_") for p in rundir.checkpoints())


@pytest.mark.slow
def test_a_checkpoint_evaluates_on_its_own_config_and_keeps_its_safety_limits(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from dist_tlc.policy import CheckpointController
    root = Path(__file__).resolve().parent.parent
    cfg = load_config("smoke", {"train.algo": "a3c", "train.runs_dir": str(tmp_path), "train.eval_every_episodes": 0,
                                "train.max_steps": 16, "a3c.rollout_steps": 8, "env.max_red": 40,
                                "env.max_red_by": "lane",
                                "scenario.episode_seconds": 100, "train.tensorboard": False})
    rundir = RunDir(tmp_path / "run")
    rundir.write_config(cfg)
    run_debug(cfg, rundir, echo=False)
    # under the defaults (no max_red), the trained guard still applies to the trained controller
    controller = CheckpointController(str(rundir.path), load_config(None))
    assert (controller.env_config.max_red, controller.env_config.max_red_by) == (40, "lane")
    # a limit the evaluation config sets explicitly is tried on it instead (and the rest stay its own)
    tried = CheckpointController(str(rundir.path), load_config(None, {"env.all_red": 2, "env.max_red": 30}))
    assert (tried.env_config.all_red, tried.env_config.max_red, tried.env_config.max_red_by) == (2, 30, "lane")
    by_phase = CheckpointController(str(rundir.path), load_config(None, {"env.max_red_by": "phase"}))
    assert by_phase.env_config.max_red_by == "lane"  # "phase" is the default: not an explicit choice
    own = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--controller", f"checkpoint:{rundir.path}",
                          "--episodes", "1"], cwd=root, capture_output=True, text=True, timeout=300)
    assert own.returncode == 0, own.stderr[-2000:]
    assert f"evaluating on {rundir.path / 'config.toml'}" in own.stderr
    assert "| decisions " in own.stdout and "20.00 ± 0.00" in own.stdout  # the run's 100 s episodes, 5 s steps
    other = subprocess.run([sys.executable, "-m", "dist_tlc", "evaluate", "--config", "smoke", "--controller",
                            f"checkpoint:{rundir.path}", "--episodes", "1"], cwd=root, capture_output=True, text=True,
                           timeout=300)
    assert other.returncode == 0, other.stderr[-2000:]
    assert "scenario.episode_seconds = 100 -> 200" in other.stderr, other.stderr
    assert "env.max_red" not in other.stderr
