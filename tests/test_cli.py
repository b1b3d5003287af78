"""`dist-tlc` / `python -m dist_tlc`: one command, shipped configs by name, and a wheel that holds them."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from dist_tlc.commands import cli
from dist_tlc.config import ConfigError, config_path, load_config, shipped_configs, shipped_configs_dir

ROOT = Path(__file__).resolve().parent.parent


def run_module(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "dist_tlc", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def test_version_and_usage_through_python_m():
    proc = run_module("--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("dist-tlc ")
    proc = run_module()
    assert proc.returncode == 0
    for name in cli.SUBCOMMANDS:
        assert f"  {name}" in proc.stdout


def test_an_unknown_subcommand_is_an_error_listing_the_real_ones(capsys):
    assert cli.main(["trian"]) == 2
    err = capsys.readouterr().err
    assert "unknown subcommand 'trian'" in err and "train" in err


@pytest.mark.parametrize("name", [n for n in cli.SUBCOMMANDS if n != "configs"])
def test_every_subcommand_has_help_under_its_dist_tlc_name_with_an_example(name, capsys, monkeypatch):
    # in this process (`python -m dist_tlc` is the test above): cli.main as the entry point calls it,
    # without an interpreter's start and torch's import per subcommand
    monkeypatch.setattr(sys, "argv", ["dist-tlc"])  # cli.main names argparse's prog there
    with pytest.raises(SystemExit) as end:
        cli.main([name, "--help"])
    out = capsys.readouterr()
    assert end.value.code == 0, out.err
    assert out.out.startswith(f"usage: dist-tlc {name}")
    examples = [line for line in out.out.splitlines() if line.strip().startswith(f"dist-tlc {name} ")]
    assert examples, f"dist-tlc {name} --help shows no example:\n{out.out}"


def test_shipped_configs_load_by_name_and_the_listing_names_them(capsys):
    names = shipped_configs()
    assert {"a3c_paper", "a3c_tuned", "grid4x4_baselines"} <= set(names)
    assert cli.main(["configs"]) == 0
    out = capsys.readouterr().out
    for n in names:
        assert f"  {n}\n" in out
    by_name = load_config("grid4x4_baselines")
    by_path = load_config(ROOT / "configs" / "grid4x4_baselines.toml")
    assert by_name.fingerprint() == by_path.fingerprint()
    # scenario files resolve against the shipped config's folder, wherever the command runs from
    assert Path(by_name.scenario.sumocfg).is_file()
    assert config_path("a3c_tuned.toml") == shipped_configs_dir() / "a3c_tuned.toml"


def test_a_missing_config_names_itself_and_the_shipped_ones(tmp_path):
    with pytest.raises(ConfigError, match=r"config file not found: a3c_tunde .*a3c_tuned"):
        load_config("a3c_tunde")
    # a path that is not a bare name never falls back to a shipped config of the same stem
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "a3c_tuned.toml")


def test_the_wheel_lists_every_subpackage_and_ships_the_configs_and_their_networks():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    subpackages = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "dist_tlc").rglob("__init__.py")}
    missing = subpackages - set(tool["packages"])
    assert not missing, f"pyproject.toml [tool.setuptools] packages lacks {sorted(missing)}"
    assert tool["package-dir"]["dist_tlc.shipped_configs"] == "configs"
    patterns = tool["package-data"]["dist_tlc.shipped_configs"]
    configs = ROOT / "configs"
    shipped = {p for pat in patterns for p in configs.glob(pat)}
    # every file a shipped config points at is in the package data
    for toml in configs.glob("*.toml"):
        sc = load_config(toml).scenario
        for f in [sc.net_file, *sc.route_file.split(","), sc.sumocfg]:
            if f and Path(f).resolve().is_relative_to(configs.resolve()):
                assert Path(f).resolve() in {p.resolve() for p in shipped}, f"{toml.name}: {f} not shipped"
