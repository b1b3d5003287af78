"""TensorBoard: the run's CSV numbers as scalars, live (train.tensorboard) or exported afterwards."""
from __future__ import annotations

import importlib.util

import pytest

from dist_tlc.config import ConfigError, load_config
from dist_tlc.host import read_csv
from dist_tlc.rundir import RunDir
from dist_tlc.tools.tensorboard import EXPORTED, export_run, scalars

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # noqa: E402


def read_scalars(logdir) -> dict[str, list[tuple[int, float]]]:
    ea = EventAccumulator(str(logdir))
    ea.Reload()
    return {tag: [(e.step, e.value) for e in ea.Scalars(tag)] for tag in ea.Tags()["scalars"]}


def test_rows_become_tagged_scalars_against_decisions():
    step, values = scalars("metrics", {"time_s": "120", "train/steps": "640", "loss/value_loss": "0.25",
                                       "eval/mean_delay": "", "train/mean_reward": "nan", "note": "x"})
    assert step == 640
    assert values == {"loss/value_loss": 0.25, "perf/wall_minutes": 2.0}  # blanks, NaN and untagged columns skipped
    step, values = scalars("eval", {"train_steps": "90", "controller": "a3c-camera", "mean_delay": "31.5"})
    assert (step, values) == (90, {"eval_episodes/a3c-camera/mean_delay": 31.5})
    assert scalars("eval", {"controller": "x", "mean_delay": "3"})[0] is None  # no x: nothing to plot


@pytest.mark.slow
@pytest.mark.sumo
def test_a_debug_run_writes_live_scalars_equal_to_its_csv_and_export_refuses_to_double_them(tmp_path):
    from dist_tlc.wiring import run_debug
    cfg = load_config("smoke", {"train.algo": "a3c", "train.runs_dir": str(tmp_path), "train.tensorboard": True,
                                "train.eval_every_episodes": 1, "train.eval_episodes": 1, "train.max_steps": 96,
                                "train.log_every_seconds": 0.2, "a3c.rollout_steps": 8})
    rundir = RunDir(tmp_path / "run")
    rundir.write_config(cfg)
    run_debug(cfg, rundir, echo=False)
    got = read_scalars(tmp_path / "run" / "tensorboard")
    rows = read_csv(tmp_path / "run" / "metrics.csv")
    want = [(int(r["train/steps"]), float(r["loss/value_loss"])) for r in rows if r["loss/value_loss"]]
    assert want and [s for s, _ in want] == [s for s, _ in got["loss/value_loss"]]
    # the CSV keeps 6 significant digits, TensorBoard float32
    assert [v for _, v in got["loss/value_loss"]] == pytest.approx([v for _, v in want], rel=1e-5)
    episodes = read_csv(tmp_path / "run" / "episodes.csv")
    assert [s for s, _ in got["episode/mean_waiting_time"]] == [int(e["steps"]) for e in episodes]
    assert any(t.startswith("eval_episodes/") for t in got), sorted(got)
    with pytest.raises(FileExistsError, match="written live"):
        export_run(tmp_path / "run")


def test_export_from_csv_is_repeatable_and_does_not_double(tmp_path):
    run = RunDir(tmp_path / "run")
    for k in range(1, 4):
        run.append_row("metrics", {"time_s": 10 * k, "train/steps": 100 * k, "loss/policy_loss": 0.1 * k})
        run.append_row("episodes", {"episodes": k, "steps": 100 * k, "mean_delay": 40 - k})
    for _ in range(2):
        logdir, n = export_run(run.path)
    assert n == 3 * 2 + 3 and (logdir / EXPORTED).is_file()
    got = read_scalars(logdir)
    assert [s for s, _ in got["loss/policy_loss"]] == [100, 200, 300]
    assert [v for _, v in got["episode/mean_delay"]] == [39, 38, 37]
    with pytest.raises(FileNotFoundError, match="not a run directory"):
        export_run(tmp_path)


def test_auto_writes_when_installed_and_asking_without_the_package_is_a_config_error(monkeypatch):
    assert load_config("smoke").train.tensorboard == "auto" and load_config("smoke").train.writes_tensorboard
    assert not load_config("smoke", {"train.tensorboard": False}).train.writes_tensorboard
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "tensorboard" else real(name, *a))
    assert not load_config("smoke").train.writes_tensorboard  # auto: quietly off without the package
    with pytest.raises(ConfigError, match="pip install tensorboard"):
        load_config("smoke", {"train.tensorboard": True})
    with pytest.raises(ConfigError, match="train.tensorboard"):
        load_config("smoke", {"train.tensorboard": "yes"})
