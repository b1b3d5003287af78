"""A user's files are never silently reinterpreted, and bad input is one line (issue 22).

- the sumocfg's <time> window against scenario.begin / end / episode_seconds (one rule, one line);
- the sumocfg's other options: passed to SUMO (SUMO is asked what it got) or named as not used;
- baselines under the agent's safety limits: the same rule in `evaluate` and in the report;
- a checkpoint that cannot be read or does not fit, --map without matplotlib, CLI flags, --resume
  on a missing directory, compare on a file that is not rows: one line, exit code 2.
"""
from __future__ import annotations

import json
import logging
import sys

import numpy as np
import pytest
import torch

import netfixtures as nf
from dist_tlc.config import ConfigError, load_config
from dist_tlc.scenario import ScenarioError, load_scenario
from dist_tlc.scenario.loader import teleport_time


def one_junction(tmp_path, time: str = "", options: str = "", flows_end: float = 3600.0):
    """A 1-signal network with flows, a sumocfg over it (with `time` inside <time> and `options` at
    the top level) and a config naming the sumocfg; returns the config's path."""
    net = nf.grid(tmp_path, 1, 1, name="one")
    entries, exits = nf.fringe_edges(net)
    nf.flows(tmp_path / "one.rou.xml", [(entries[0], exits[-1]), (entries[-1], exits[0])], 0.1, 0, flows_end)
    (tmp_path / "one.sumocfg").write_text(
        '<configuration>\n  <input><net-file value="one.net.xml"/><route-files value="one.rou.xml"/></input>\n'
        + (f"  <time>{time}</time>\n" if time else "") + options + "</configuration>\n")
    out = tmp_path / "one.toml"
    out.write_text('[scenario]\nkind = "files"\nsumocfg = "one.sumocfg"\n[env]\nobservation = "vector"\n'
                   '[train]\neval_every_episodes = 0\n')
    return out


def lines(caplog, path) -> list[str]:
    return [r.getMessage() for r in caplog.records if str(path) in r.getMessage()]


# ------------------------------------------------------------------ the episode window
def test_a_sumo_rl_style_end_is_capped_and_an_explicit_length_wins_in_one_line(tmp_path, caplog):
    cfg = one_junction(tmp_path, '<begin value="0"/><end value="100000"/>')
    sumocfg = tmp_path / "one.sumocfg"
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        sc = load_scenario(load_config(cfg).scenario)
        load_scenario(load_config(cfg).scenario)  # loaded again (every process does): no second line
    assert (sc.begin, sc.end) == (0.0, 1000.0), "100000 s is 'until done', not an episode"
    (said,) = lines(caplog, sumocfg)
    assert "[0, 1000)" in said and "100000" in said and "capped" in said and "scenario.end = 100000" in said
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        sc = load_scenario(load_config(cfg, {"scenario.episode_seconds": 600}).scenario)
    assert (sc.begin, sc.end) == (0.0, 600.0)
    (said,) = lines(caplog, sumocfg)
    assert "scenario.episode_seconds = 600 overrides its <end> 100000" in said
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        sc = load_scenario(load_config(cfg, {"scenario.end": 100000.0}).scenario)
    assert sc.end == 100000.0, "scenario.end asks for all of it"
    assert lines(caplog, sumocfg) == [], "the file and the config agree: nothing to say"


def test_a_window_within_a_day_is_the_files_unless_the_config_sets_begin_end_or_length(tmp_path, caplog):
    cfg = one_junction(tmp_path, '<begin value="300"/><end value="900"/>')
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        assert (lambda s: (s.begin, s.end))(load_scenario(load_config(cfg).scenario)) == (300.0, 900.0)
    assert any("its <end> 900 is used" in m for m in lines(caplog, tmp_path / "one.sumocfg"))
    for overrides, window, said in (
            ({"scenario.begin": 0.0}, (0.0, 900.0), "scenario.begin = 0 overrides its <begin> 300"),
            ({"scenario.end": 600.0}, (300.0, 600.0), "scenario.end = 600 overrides its <end> 900"),
            ({"scenario.episode_seconds": 120}, (300.0, 420.0), "scenario.episode_seconds = 120 overrides")):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
            sc = load_scenario(load_config(cfg, overrides).scenario)
        assert (sc.begin, sc.end) == window, overrides
        assert any(said in m for m in lines(caplog, tmp_path / "one.sumocfg")), (overrides, caplog.text)
    with pytest.raises(ScenarioError, match=r"\[300, 200\) s is empty.*scenario.end"):
        load_scenario(load_config(cfg, {"scenario.end": 200.0}).scenario)


@pytest.mark.sumo
def test_gymnasium_make_episode_seconds_wins_over_the_sumocfg_end(tmp_path):
    import gymnasium
    import dist_tlc  # noqa: F401 - registers the ids
    one_junction(tmp_path, '<begin value="0"/><end value="100000"/>')
    env = gymnasium.make("dist_tlc/Junction-v0", sumocfg=str(tmp_path / "one.sumocfg"), observation="vector",
                         episode_seconds=120)
    try:
        assert env.unwrapped.episode_seconds == 120
        env.reset(seed=0)
        steps, done = 0, False
        while not done:
            _, _, terminated, truncated, info = env.step(0)
            steps, done = steps + 1, terminated or truncated
        assert steps == 120 // 5 and info["sim_time"] == 121.0
    finally:
        env.close()


# ------------------------------------------------------------------ the sumocfg's other options
OPTIONS = ('  <lateral-resolution value="0.8"/>\n  <processing><collision.action value="none"/></processing>\n'
           '  <gui-settings-file value="view.xml"/>\n  <seed value="5"/>\n  <step-length value="0.5"/>\n'
           '  <output><summary-output value="summary.xml"/></output>\n  <time-to-teleport value="-1"/>\n')


@pytest.mark.sumo
def test_top_level_and_section_options_reach_sumo_and_the_rest_are_named(tmp_path, caplog):
    from dist_tlc.env import make_network_env
    from dist_tlc.env import network_env
    cfg = one_junction(tmp_path, options=OPTIONS)
    (tmp_path / "view.xml").write_text("<viewsettings/>\n")
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        sc = load_scenario(load_config(cfg).scenario)
    assert sc.extra_args == ["--lateral-resolution", "0.8", "--collision.action", "none",
                             "--gui-settings-file", str((tmp_path / "view.xml").resolve())]
    assert sc.time_to_teleport == -1.0
    (said,) = [m for m in lines(caplog, tmp_path / "one.sumocfg") if "passed to SUMO" in m]
    assert "not used: seed=5, step-length=0.5" in said and "summary-output=summary.xml" in said
    with make_network_env(load_config(cfg, {"scenario.episode_seconds": 50})) as env:
        libsumo = network_env.libsumo
        assert libsumo.simulation.getOption("collision.action") == "none"
        assert float(libsumo.simulation.getOption("lateral-resolution")) == 0.8
        assert float(libsumo.simulation.getOption("step-length")) == 1.0, "dist_tlc steps 1 s"
        env.reset(seed=0)
    assert not (tmp_path / "summary.xml").exists(), "outputs are not written"


def test_an_option_sumo_does_not_know_is_refused_and_synonyms_are_read(tmp_path):
    cfg = one_junction(tmp_path, options='  <time-to-teleprt value="3"/>\n')
    with pytest.raises(ScenarioError, match=r"one\.sumocfg: <time-to-teleprt> is not an option of SUMO"):
        load_scenario(load_config(cfg).scenario)
    (tmp_path / "syn.sumocfg").write_text('<configuration><input><net value="one.net.xml"/><routes value="one.rou.xml"/>'
                                          '</input><time><e value="600"/></time></configuration>')
    sc = load_scenario(load_config(cfg, {"scenario.sumocfg": str(tmp_path / "syn.sumocfg")}).scenario)
    assert sc.net_file == (tmp_path / "one.net.xml").resolve() and sc.end == 600.0


def test_the_files_teleport_time_wins_unless_env_time_to_teleport_is_set(tmp_path, caplog):
    cfg = one_junction(tmp_path, options='  <time-to-teleport value="-1"/>\n')
    sc = load_scenario(load_config(cfg).scenario)
    with caplog.at_level(logging.WARNING, logger="dist_tlc.scenario"):
        assert teleport_time(sc, load_config(cfg).env) == "-1"
        assert teleport_time(sc, load_config(cfg, {"env.time_to_teleport": 30}).env) == "30"
    said = lines(caplog, tmp_path / "one.sumocfg")
    assert len(said) == 2 and "-1 is used" in said[0] and "env.time_to_teleport = 30 overrides" in said[1]
    (tmp_path / "plain").mkdir()
    plain = load_scenario(load_config(one_junction(tmp_path / "plain")).scenario)
    assert teleport_time(plain, load_config(cfg).env) == "300", "no value in the file: the env's"


@pytest.mark.sumo
def test_sumo_gets_the_files_teleport_time(tmp_path):
    from dist_tlc.env import make_network_env
    from dist_tlc.env import network_env
    cfg = one_junction(tmp_path, options='  <time-to-teleport value="-1"/>\n')
    with make_network_env(load_config(cfg, {"scenario.episode_seconds": 50})):
        assert float(network_env.libsumo.simulation.getOption("time-to-teleport")) == -1.0


# ------------------------------------------------------------------ baselines and the agent's limits
@pytest.mark.sumo
def test_a_baseline_runs_without_the_agents_limits_in_evaluate_and_in_the_report(tmp_path):
    from dist_tlc.episodes import evaluate
    from dist_tlc.tools.report import _default_evaluate, baseline_cfg
    cfg_file = one_junction(tmp_path)
    plain = load_config(cfg_file, {"scenario.episode_seconds": 200})
    limited = load_config(cfg_file, {"scenario.episode_seconds": 200, "env.max_red": 20})
    spec = "fixed-time:100000"  # holds green 0: max_red would force the other green
    (free,) = evaluate(plain, spec, 1, 3)
    (ours,) = evaluate(limited, spec, 1, 3)
    (report,) = _default_evaluate(baseline_cfg(limited), spec, 1, 3)
    (guarded,) = evaluate(limited, spec, 1, 3, guard_baselines=True)
    drop = ("signals",)
    assert {k: v for k, v in ours.items() if k not in drop} == {k: v for k, v in free.items() if k not in drop}
    assert ours["mean_waiting_time"] == report["mean_waiting_time"] and ours["forced_switches"] == 0
    assert guarded["forced_switches"] > 0 and guarded["mean_waiting_time"] != ours["mean_waiting_time"]


@pytest.mark.sumo
def test_evaluate_says_the_baseline_rule_once(tmp_path, capsys):
    from dist_tlc.commands import evaluate as cmd
    cfg_file = one_junction(tmp_path)
    assert cmd.main(["--config", str(cfg_file), "--controller", "fixed-time,max-pressure", "--episodes", "1",
                     "--set", "scenario.episode_seconds=50", "--set", "env.max_red=20"]) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if "own rules" in line]
    assert len(notes) == 1 and "fixed-time, max-pressure" in notes[0] and "env.max_red = 20" in notes[0], err


# ------------------------------------------------------------------ one line instead of a traceback
def one_line(capsys, rc: int, *wanted: str) -> str:
    out = capsys.readouterr()
    assert rc == 2, out
    lines_ = out.err.strip().splitlines()
    errors = [line for line in lines_ if line.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in out.err, out.err
    for w in wanted:
        assert w in errors[0], (w, errors[0])
    return errors[0]


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 truncated", b"not a checkpoint at all"])
def test_an_unreadable_checkpoint_file_is_one_line(tmp_path, capsys, content):
    from dist_tlc.commands import evaluate as cmd
    bad = tmp_path / "bad.pt"
    bad.write_bytes(content)
    for extra in ([], ["--config", str(one_junction(tmp_path))]):  # its own config, or another one
        one_line(capsys, cmd.main(["--controller", f"checkpoint:{bad}", "--episodes", "1", *extra]),
                 str(bad), "not a readable dist_tlc checkpoint")


def fake_checkpoint(cfg, path):
    """What the learner saves, without training: the network for cfg's scenario, its config."""
    from dist_tlc.policy import build_policy
    torch.save({"model": build_policy(cfg).state_dict(), "counters": {"updates": 7}, "config": cfg.to_toml()}, path)
    return path


def test_a_checkpoint_of_another_network_names_both_before_any_episode(tmp_path, capsys):
    from dist_tlc.commands import evaluate as cmd
    net = nf.grid(tmp_path, 2, 2)
    entries, exits = nf.fringe_edges(net)
    grid = load_config(nf.config(tmp_path, net, nf.flows(tmp_path / "g.rou.xml", [(entries[0], exits[-1])], 0.1)))
    pt = fake_checkpoint(grid, tmp_path / "grid.pt")
    single = one_junction(tmp_path)
    err = one_line(capsys, cmd.main(["--config", str(single), "--controller", f"checkpoint:{pt}", "--episodes", "1"]),
                   f"checkpoint:{pt} does not fit this scenario", "trained for 4 signals", "this scenario has 1 signal,")
    assert "episode" not in capsys.readouterr().err
    assert "torso" in err, "the first weight that differs is named"
    # the same network: no complaint from the check (and the shapes agree)
    from dist_tlc.policy import CheckpointController
    assert CheckpointController(str(pt), grid).name.endswith("@7")


def test_map_without_matplotlib_fails_before_evaluating(tmp_path, capsys, monkeypatch):
    from dist_tlc.commands import evaluate as cmd
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # `import matplotlib` raises ImportError
    rc = cmd.main(["--config", str(one_junction(tmp_path)), "--controller", "fixed-time", "--episodes", "1",
                   "--map", str(tmp_path / "m.png"), "--json", str(tmp_path / "rows.json")])
    one_line(capsys, rc, "--map", "needs matplotlib", "nothing was evaluated")
    assert not (tmp_path / "rows.json").exists()


@pytest.mark.sumo
def test_evaluate_map_says_what_it_shows_and_in_which_unit(tmp_path, capsys, monkeypatch):
    """The map of `evaluate --map` names its episodes, seeds and config, and its colour bar its unit."""
    from dist_tlc.commands import evaluate as cmd
    from dist_tlc.tools import netmap
    pytest.importorskip("matplotlib")
    figs = []
    real = netmap._save
    monkeypatch.setattr(netmap, "_save", lambda fig, canvas, out: (figs.append(fig), real(fig, canvas, out))[1])
    config = one_junction(tmp_path)  # a long name: the title must wrap to stay in the picture
    config = config.rename(config.with_name("one_junction_with_its_flows_for_the_map_title.toml"))
    rc = cmd.main(["--config", str(config), "--controller", "fixed-time", "--episodes", "2", "--seed", "7",
                   "--set", "scenario.episode_seconds=50", "--map", str(tmp_path / "m.png")])
    assert rc == 0, capsys.readouterr().err
    (fig,) = figs
    # both wrapped to the figure's size
    assert fig.get_suptitle().replace("\n", " ") == f"Mean queue per signal over 2 episodes, seeds 7..8 ({config.name})"
    assert [ax.get_ylabel().replace("\n", " ") for ax in fig.axes if ax.get_ylabel()] == [
        "mean queue (halted vehicles on the signal's incoming lanes)"]
    renderer = fig.canvas.get_renderer()  # the title and the colour bar's label inside the picture
    for text in (fig._suptitle, *(ax.yaxis.label for ax in fig.axes if ax.get_ylabel())):
        box = text.get_window_extent(renderer)
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1, text.get_text()


@pytest.mark.sumo
def test_a_map_that_fails_after_the_episodes_keeps_the_json_rows(tmp_path, capsys):
    from dist_tlc.commands import evaluate as cmd
    pytest.importorskip("matplotlib")
    rows = tmp_path / "rows.json"
    (tmp_path / "a_file").write_text("")  # the map's folder cannot be made
    rc = cmd.main(["--config", str(one_junction(tmp_path)), "--controller", "fixed-time", "--episodes", "1",
                   "--set", "scenario.episode_seconds=50", "--map", str(tmp_path / "a_file" / "m.png"),
                   "--json", str(rows)])
    one_line(capsys, rc, "--map")
    assert [r["controller"] for r in json.loads(rows.read_text())] == ["fixed-time"]


@pytest.mark.parametrize("args, wanted, not_wanted", [
    (["--workers", "0"], "--workers must be in [1, 1024], got 0", "smoke.toml"),
    (["--max-minutes", "-1"], "--max-minutes must be in [0.0, 10000000], got -1.0", "smoke.toml"),
    (["--max-steps", "-5"], "--max-steps must be in", "smoke.toml"),
    (["--set", "scenario.episod_seconds=60"], "--set scenario.episod_seconds: unknown key; [scenario] has: "
                                               "arm_length, arrival_rate, begin,", "smoke.toml"),
    (["--set", "train.workers=0"], "--set train.workers=0: train.workers = 0", "smoke.toml"),
])
def test_a_bad_flag_is_named_as_the_flag_not_blamed_on_the_config(args, wanted, not_wanted, capsys):
    from dist_tlc.commands import train
    err = one_line(capsys, train.main(["--config", "configs/smoke.toml", *args]), wanted)
    assert not_wanted not in err


def test_a_bad_value_in_the_file_still_names_the_file(tmp_path):
    (tmp_path / "c.toml").write_text("[train]\nworkers = 0\n")
    with pytest.raises(ConfigError, match=r"train.workers = 0; expected a value in \[1, 1024\] in .*c\.toml"):
        load_config(tmp_path / "c.toml", {"train.seed": 3}, overrides_from="--set")


def test_resume_of_a_missing_or_foreign_directory_says_so(tmp_path, capsys):
    from dist_tlc.commands import train
    err = one_line(capsys, train.main(["--resume", str(tmp_path / "gone")]), "the directory does not exist")
    assert "shipped" not in err
    one_line(capsys, train.main(["--resume", str(tmp_path)]), "no config.toml there")


def test_compare_on_a_file_that_is_not_rows_says_what_it_expected(tmp_path, capsys):
    from dist_tlc.commands import compare
    cache = tmp_path / "baselines.json"
    cache.write_text(json.dumps({"format": "dist_tlc-baselines-1", "entries": {"k": {"rows": {}}}}))
    one_line(capsys, compare.main([str(cache), "--against", "actuated"]), "baseline cache", "evaluate --json")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"a": 1}))
    one_line(capsys, compare.main([str(other), "--against", "actuated"]), "expected the rows", "a JSON dict")
    rows = tmp_path / "rows.json"
    rows.write_text(json.dumps([{"controller": "actuated", "seed": 1, "mean_waiting_time": 3.0}]))
    one_line(capsys, compare.main([str(rows), "--against", "actuated", "--metric", "mean_delay"]),
             "--metric mean_delay", "mean_waiting_time")
    assert compare.main([str(rows), "--against", "actuated"]) == 0
    assert np.isclose(float(capsys.readouterr().out.splitlines()[2].split("|")[3]), 3.0)
