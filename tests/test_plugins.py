"""train.plugins: a user's reward, observation or controller, defined in a module outside the package,
known to every process of a run (learner, actors, evaluator), to evaluate and to the Gymnasium env."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from dist_tlc.config import ConfigError, load_config

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"

# a reward whose value shows where it ran: a constant, and a marker line per process that imports it
# and per process that calls it
PLUGIN = """
import os
from pathlib import Path

from dist_tlc.env.rewards import register_reward

MARKS = Path(os.environ["PLUGIN_MARKS"])
with open(MARKS, "a") as f:
    f.write(f"imported {os.getpid()}\\n")
_called = False


@register_reward("{name}")
def seven_below(m):
    global _called
    if not _called:
        _called = True
        with open(MARKS, "a") as f:
            f.write(f"called {os.getpid()}\\n")
    return -7.0
"""


def write_plugin(folder: Path, module: str, reward: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{module}.py"
    path.write_text(PLUGIN.replace("{name}", reward))
    return path


def marks(path: Path) -> dict[str, set[int]]:
    out: dict[str, set[int]] = {"imported": set(), "called": set()}
    for line in path.read_text().splitlines():
        what, pid = line.split()
        out[what].add(int(pid))
    return out


@pytest.mark.sumo
@pytest.mark.slow
def test_a_users_reward_module_is_used_by_every_process_of_a_two_worker_run(tmp_path):
    """dist-tlc train --workers 2 with train.plugins naming a module on PYTHONPATH: the learner, both
    actors and the evaluator import it (each validates the config it is sent), the actors and the
    evaluator run it, and the training episodes' reward is its constant."""
    write_plugin(tmp_path / "mine", "my_rewards", "seven_below")
    marks_file = tmp_path / "marks.txt"
    env = {**os.environ, "PYTHONPATH": f"{tmp_path / 'mine'}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "PLUGIN_MARKS": str(marks_file)}
    run = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "dist_tlc", "train", "--config", str(SMOKE), "--workers", "2",
                           "--max-steps", "400", "--run-dir", str(run),  # 10 episodes of 40 decisions
                           "--set", 'train.plugins=["my_rewards"]', "--set", 'env.reward="seven_below"',
                           "--set", 'env.observation="vector"', "--set", "env.reward_scale=0.5",
                           "--set", "train.eval_every_episodes=2"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    seen = marks(marks_file)
    # learner + 2 actors + 1 evaluator imported it; the actors and the evaluator called it
    assert len(seen["imported"]) >= 4, seen
    assert len(seen["called"]) >= 3, seen
    assert seen["called"] < seen["imported"]
    with open(run / "episodes.csv") as f:
        episodes = list(csv.DictReader(f))
    assert episodes, "no training episode finished in the run"
    assert {int(r["actor_id"]) for r in episodes} == {0, 1}
    assert all(float(r["mean_reward"]) == pytest.approx(-3.5) for r in episodes)  # -7 x reward_scale 0.5
    with open(run / "eval.csv") as f:
        evals = list(csv.DictReader(f))
    assert evals and all(float(r["mean_reward"]) == pytest.approx(-3.5) for r in evals)
    assert 'plugins = ["my_rewards"]' in (run / "config.toml").read_text()


def test_a_plugin_file_is_relative_to_the_config_and_saved_absolute(tmp_path, monkeypatch):
    monkeypatch.setenv("PLUGIN_MARKS", str(tmp_path / "marks.txt"))
    write_plugin(tmp_path / "cfg", "local_reward_a", "local_a")
    (tmp_path / "cfg" / "my.toml").write_text('[env]\nreward = "local_a"\n[train]\nplugins = ["local_reward_a.py"]\n')
    monkeypatch.chdir(tmp_path)  # not the config's folder
    cfg = load_config(tmp_path / "cfg" / "my.toml")
    assert cfg.env.reward == "local_a"
    assert cfg.train.plugins == [str((tmp_path / "cfg" / "local_reward_a.py").resolve())]
    # the saved config (what actors, evaluators and --resume read) loads from anywhere, and imports once
    saved = tmp_path / "elsewhere" / "config.toml"
    saved.parent.mkdir()
    saved.write_text(cfg.to_toml())
    assert load_config(saved).env.reward == "local_a"
    assert len(marks(tmp_path / "marks.txt")["imported"]) == 1


def test_a_plugin_registers_a_controller_for_evaluate(tmp_path, monkeypatch):
    (tmp_path / "hold_plugin.py").write_text(textwrap.dedent("""
        from dist_tlc.baselines import FixedTime
        from dist_tlc.episodes import register_controller
        register_controller("hold-long", lambda arg, cfg: FixedTime(float(arg or 60)), usage="hold-long[:S]")
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    from dist_tlc.episodes import make_controller
    cfg = load_config(SMOKE, {"train.plugins": ["hold_plugin"]})
    assert make_controller("hold-long:45", cfg).name.startswith("fixed-time")


def test_an_unknown_reward_without_its_plugin_names_the_registered_ones():
    with pytest.raises(ConfigError, match="env.reward = 'not_registered_anywhere'"):
        load_config(SMOKE, {"env.reward": "not_registered_anywhere"})


def test_a_missing_plugin_is_one_error_naming_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"train.plugins: no module 'no_such_plugin_mod' here .*PYTHONPATH"):
        load_config(SMOKE, {"train.plugins": ["no_such_plugin_mod"]})
    with pytest.raises(ConfigError, match="train.plugins: 'nowhere/x.py': no such file"):
        load_config(SMOKE, {"train.plugins": ["nowhere/x.py"]})


def test_a_plugin_that_fails_names_its_file_and_line(tmp_path):
    bad = tmp_path / "broken_plugin_b.py"
    bad.write_text("x = 1\nraise RuntimeError('my bug')\n")
    with pytest.raises(ConfigError, match=r"importing .*broken_plugin_b.py' failed at .*broken_plugin_b.py:2: "
                                          r"RuntimeError: my bug"):
        load_config(SMOKE, {"train.plugins": [str(bad)]})
    # a module the plugin imports that is missing is the plugin's failure, not "no module <plugin>"
    (tmp_path / "needs_other_c.py").write_text("import not_installed_anywhere_c\n")
    sys.path.insert(0, str(tmp_path))
    try:
        with pytest.raises(ConfigError, match="importing 'needs_other_c' failed .*not_installed_anywhere_c"):
            load_config(SMOKE, {"train.plugins": ["needs_other_c"]})
    finally:
        sys.path.remove(str(tmp_path))


@pytest.mark.sumo
def test_a_plugin_observation_reaches_the_gymnasium_env(tmp_path):
    """The observation example of docs/design.md as a plugin file, through gymnasium.make's overrides
    (in a fresh process: the registries are per process)."""
    (tmp_path / "density_obs.py").write_text(textwrap.dedent("""
        import numpy as np
        from dist_tlc.observations import Observation, register_observation

        @register_observation("density")
        class Density(Observation):
            def frame_shape_for(self):
                return (self.n_lanes,)
            def frame(self, view):
                return view.counts.astype(np.float32) / 20.0
    """))
    script = textwrap.dedent(f"""
        import gymnasium as gym
        import dist_tlc
        env = gym.make("dist_tlc/Paper-v0", episode_seconds=30, observation="density",
                       overrides={{"train.plugins": [{str(tmp_path / 'density_obs.py')!r}]}})
        obs, _ = env.reset(seed=0)
        for _ in range(3):
            obs, *_ = env.step(0)
        print(obs.shape, obs.dtype, float(obs.max()))
        env.close()
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    shape, dtype, top = proc.stdout.split(") ")[0] + ")", *proc.stdout.split(") ")[1].split()
    assert shape == "(4,)" and dtype == "float32" and 0 < float(top) <= 1
