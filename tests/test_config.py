"""Config: defaults, rejection of bad input naming the key, and the TOML round trip. No SUMO."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from dist_tlc.config import Config, ConfigError, describe, load_config


def test_defaults_validate():
    cfg = Config().validate()
    assert cfg.env.delta_t == 5 and cfg.env.yellow_time == 3 and cfg.scenario.arrival_rate == 0.1
    assert load_config() == Config()


@pytest.mark.parametrize("overrides, named", [
    ({"nosuch.key": 1}, "nosuch"),
    ({"env.nosuch": 1}, "env.nosuch"),
    ({"env.delta_t": "5"}, "env.delta_t"),  # wrong type: a string for an int
    ({"train.workers": True}, "train.workers"),  # a bool is not an int
    ({"apex.double": 1}, "apex.double"),  # an int is not a bool
    ({"a3c.lr": "fast"}, "a3c.lr"),
    ({"train.workers": 0}, "train.workers"),
    ({"a3c.rollout_steps": 0}, "a3c.rollout_steps"),
    ({"env.yellow_time": 5}, "env.yellow_time"),  # yellow >= delta_t (5)
    ({"env.delta_t": 3}, "env.yellow_time"),  # the same rule seen from the other key
    ({"scenario.arrival_rate": 1.5}, "scenario.arrival_rate"),
    ({"scenario.kind": "osm"}, "scenario.kind"),
    ({"env.observation": "lidar"}, "env.observation"),
    ({"apex.min_replay": 10**9}, "apex.min_replay"),  # more than the capacity
    ({"scenario.kind": "files"}, "scenario.sumocfg"),  # files without any file
    ({"delta_t": 5}, "delta_t"),  # not section.key
])
def test_bad_values_raise_config_error_naming_the_key(overrides, named):
    with pytest.raises(ConfigError, match=named.replace(".", r"\.")):
        load_config(None, overrides)


def test_unknown_key_in_a_file_names_the_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[env]\ndelta_tt = 5\n")
    with pytest.raises(ConfigError, match=r"env\.delta_tt.*bad\.toml"):
        load_config(path)


def test_missing_file_and_invalid_toml(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "absent.toml")
    (tmp_path / "broken.toml").write_text("[env\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(tmp_path / "broken.toml")


def test_ints_are_accepted_for_floats():
    cfg = load_config(None, {"a3c.lr": 1, "train.max_minutes": 2})
    assert isinstance(cfg.a3c.lr, float) and cfg.a3c.lr == 1.0 and cfg.train.max_minutes == 2.0


def test_to_toml_round_trips_through_load_config(tmp_path):
    cfg = load_config(None, {"env.observation": "vector", "a3c.lr": 3e-6, "apex.double": True,
                             "train.runs_dir": 'we"ird\\dir', "scenario.episode_seconds": 777,
                             "env.reward": "wait_added", "transport.host": "0.0.0.0"})
    path = tmp_path / "resolved.toml"
    path.write_text(cfg.to_toml())
    again = load_config(path)
    assert again.source == str(path)
    assert dataclasses.replace(again, source="") == dataclasses.replace(cfg, source="")
    assert again != Config()


def test_relative_scenario_paths_resolve_against_the_config_file(tmp_path):
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "c.toml"
    path.write_text('[scenario]\nkind = "files"\nnet_file = "n.net.xml"\nroute_file = "a.rou.xml, /abs/b.rou.xml"\n')
    sc = load_config(path).scenario
    assert sc.net_file == str(tmp_path / "sub" / "n.net.xml")
    assert sc.route_file == f"{tmp_path / 'sub' / 'a.rou.xml'},/abs/b.rou.xml"


def test_describe_lists_every_key():
    text = describe()
    for section in ("scenario", "env", "a3c", "apex", "train", "transport"):
        assert f"[{section}]" in text
    assert "rollout_steps" in text and "fov_m" in text


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parent.parent / "configs").glob("*.toml")),
                         ids=lambda p: p.name)
def test_every_shipped_config_loads_and_says_how_to_run_it(path):
    cfg = load_config(path)  # raises ConfigError naming the key if a shipped config went stale
    assert path.read_text().lstrip().startswith("#"), f"{path.name}: start with a comment saying what it is for"
    if cfg.env.observation == "vector" and cfg.train.algo in ("a3c", "apex") and "snn" in path.name:
        assert cfg.model.snn_hidden == 64  # the paper's SNN width


def test_resume_takes_budgets_workers_and_transport_and_refuses_the_rest():
    from dist_tlc.config import ConfigError, merge_for_resume
    saved = load_config(None, {"train.seed": 3, "train.workers": 2, "a3c.lr": 1e-4})
    given = load_config(None, {"train.seed": 3, "train.workers": 6, "a3c.lr": 1e-4, "train.max_minutes": 5.0,
                               "transport.actor_timeout_seconds": 30.0})
    merged = merge_for_resume(saved, given)
    assert (merged.train.workers, merged.train.max_minutes, merged.transport.actor_timeout_seconds) == (6, 5.0, 30.0)
    assert saved.train.workers == 2, "the saved config is not modified"
    for key, value in (("train.seed", 4), ("a3c.lr", 3e-4), ("env.reward", "queue")):
        other = load_config(None, {"train.seed": 3, "train.workers": 2, "a3c.lr": 1e-4, key: value})
        with pytest.raises(ConfigError, match=rf"--resume cannot change {key}"):
            merge_for_resume(saved, other)


def test_fingerprint_names_what_it_covers():
    a, b = load_config(None), load_config(None, {"train.workers": 7, "transport.data_port": 5555})
    assert a.fingerprint() == b.fingerprint(), "actor count and ports are not part of a run's identity"
    c = load_config(None, {"a3c.lr": 3e-4})
    assert a.fingerprint() != c.fingerprint()
    assert a.fingerprint(("scenario",)) == c.fingerprint(("scenario",))
    assert a.fingerprint(("scenario",), extra={"seeds": [1]}) != a.fingerprint(("scenario",), extra={"seeds": [2]})


def test_one_override_parser():
    from dist_tlc.config import ConfigError, parse_overrides
    assert parse_overrides(["a3c.lr=3e-4", "env.observation=vector", 'env.reward="queue"', "apex.double=true"]) == \
        {"a3c.lr": 3e-4, "env.observation": "vector", "env.reward": "queue", "apex.double": True}
    with pytest.raises(ConfigError, match="section.key=value"):
        parse_overrides(["a3c.lr"])
