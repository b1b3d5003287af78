"""One way to call everything (issue 24, item 5): the docs type `dist-tlc`, every subcommand they
name exists, matplotlib is a dependency, and a command that needs it says so in one line before any
work where it is missing."""
from __future__ import annotations

import glob
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from dist_tlc.commands.cli import SUBCOMMANDS

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *map(Path, sorted(glob.glob(str(ROOT / "docs" / "*.md"))))]
# launch/ scripts that are a dist-tlc subcommand (the rest maintain the repository)
WRAPPERS = {"train": "train", "evaluate": "evaluate", "report": "report", "bench": "bench", "keys": "keys",
            "soak": "soak", "compare_episodes": "compare"}


def test_the_docs_type_dist_tlc_not_the_launch_wrappers():
    found = [f"{doc.relative_to(ROOT)}:{n}: {line.strip()}" for doc in DOCS
             for n, line in enumerate(doc.read_text().splitlines(), 1)
             if re.search(r"launch/(%s)\.py" % "|".join(WRAPPERS), line)
             and "is `dist-tlc" not in line]  # the one line that says what the wrappers are
    assert found == [], "use `dist-tlc SUBCOMMAND` where a user types:\n" + "\n".join(found)


def test_every_subcommand_the_docs_name_exists_and_every_wrapper_is_one():
    named = {m for doc in DOCS for m in re.findall(r"dist-tlc ([a-z]+)", doc.read_text())}
    assert named - set(SUBCOMMANDS) - {"configs"} == set()
    for script, sub in WRAPPERS.items():
        assert sub in SUBCOMMANDS
        text = (ROOT / "launch" / f"{script}.py").read_text()
        assert f"dist_tlc.commands.{sub}" in text, f"launch/{script}.py is not the wrapper of dist-tlc {sub}"


def test_matplotlib_is_a_dependency():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(re.match(r"matplotlib\b", d) for d in deps)


def without_matplotlib(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    """`python -m dist_tlc ARGS` in a Python where `import matplotlib` fails (a sitecustomize that
    marks it missing), as in a checkout whose dependencies were not installed."""
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text("import sys\nsys.modules['matplotlib'] = None\n")
    env = {**os.environ, "PYTHONPATH": f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, "-m", "dist_tlc", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)


def test_report_without_matplotlib_is_one_line_before_any_work(tmp_path):
    # the run directory does not exist: the check comes before anything is read or evaluated
    proc = without_matplotlib(tmp_path, "report", str(tmp_path / "no_run"), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "error: dist-tlc report draws its figures with matplotlib, which is not installed: pip install matplotlib "
        "(a dependency of dist_tlc; from a checkout, pip install -e '.[plot]'); nothing was evaluated"]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_evaluate_map_without_matplotlib_is_one_line_before_any_work(tmp_path):
    proc = without_matplotlib(tmp_path, "evaluate", "--config", "grid2x2_baselines", "--controller", "actuated",
                              "--episodes", "1", "--map", str(tmp_path / "m.png"), "--json", str(tmp_path / "r.json"))
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"error: --map {tmp_path / 'm.png'} needs matplotlib (pip install matplotlib; a dependency of dist_tlc); "
        "nothing was evaluated"]
    assert not (tmp_path / "r.json").exists()
