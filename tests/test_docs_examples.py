"""Every ```python block of docs/python_api.md runs, each as a script in a fresh process, from the
repository root: the page cannot drift from the code. A block whose first line is `# file: NAME.py`
is a module the page shows (a plug-in): it is written next to each script instead of run. The tests
its sumo-rl table names exist. README's "Your own network" runs too: its four commands on a copy of
the shipped 2x2 grid's files, with the budgets cut down."""
from __future__ import annotations

import csv
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "python_api.md"
ALL = re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S)
FILE = re.compile(r"# file: (\w+\.py)\b")
MODULES = {m.group(1): block for block in ALL if (m := FILE.match(block))}  # written, not run
BLOCKS = [block for block in ALL if not FILE.match(block)]
pytestmark = pytest.mark.sumo


def test_the_page_has_its_examples():
    assert len(BLOCKS) >= 6 and "my_rewards.py" in MODULES


def test_the_tests_the_sumo_rl_table_names_exist():
    text = PAGE.read_text()
    table = text[text.index("## Coming from sumo-rl"):text.index("**Several envs in one process.**")]
    named = re.findall(r"`(test_\w+\.py)(?:::(\w+))?`", table)
    assert len(named) >= 10
    for file, name in named:
        path = ROOT / "tests" / file
        assert path.is_file(), f"the table names tests/{file}, which does not exist"
        if name:
            assert re.search(rf"^def {name}\(", path.read_text(), flags=re.M), f"tests/{file} has no {name}"


# a block that starts worker processes (SubprocVecEnv) and trains takes over 10 s: slow
@pytest.mark.parametrize("index", [pytest.param(i, marks=pytest.mark.slow) if "SubprocVecEnv" in block else i
                                   for i, block in enumerate(BLOCKS)])
def test_example_runs(index, tmp_path):
    for name, block in MODULES.items():  # a script's folder is on its sys.path: its plug-ins import
        (tmp_path / name).write_text(block)
    script = tmp_path / f"example_{index}.py"
    script.write_text(BLOCKS[index])
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f"example {index} of {PAGE.name} failed:\n{BLOCKS[index]}\n{proc.stderr[-3000:]}"
    assert proc.stdout.strip() or "learn" in BLOCKS[index], "the example prints what it shows"


README = ROOT / "README.md"


def readme_section(title: str) -> str:
    text = README.read_text()
    start = text.index(f"## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end >= 0 else None]


@pytest.mark.slow
def test_readmes_your_own_network_runs_its_four_commands(tmp_path):
    """The section's config, with the files it names copied from the shipped 2x2 grid (net and route
    file, as sumo-rl's networks come), and its commands as written; only the budgets are cut: 120 s
    episodes, 1 episode per evaluation, 15 s of training."""
    section = readme_section("Your own network")
    (config,) = re.findall(r"```toml\n(.*?)```", section, flags=re.S)
    (commands,) = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    grid = ROOT / "configs" / "nets" / "grid2x2"
    (tmp_path / "my.net.xml").write_text((grid / "grid2x2.net.xml").read_text())
    (tmp_path / "my.rou.xml").write_text((grid / "grid2x2.rou.xml").read_text())
    assert "episode_seconds = 1800" in config
    (tmp_path / "my.toml").write_text(config.replace("episode_seconds = 1800", "episode_seconds = 120"))
    lines = [line for line in commands.strip().splitlines() if line.strip()]
    assert len(lines) == 4 and all(line.startswith("dist-tlc ") for line in lines)
    for line in lines:
        line = re.sub(r"--episodes \d+", "--episodes 1", line.replace("--max-minutes 30", "--max-minutes 0.25"))
        args = shlex.split(line)[1:]
        proc = subprocess.run([sys.executable, "-m", "dist_tlc", *args], cwd=tmp_path, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, f"{line}\n{proc.stderr[-3000:]}"
    assert list((tmp_path / "runs" / "mine" / "checkpoints").glob("*.pt"))
    with open(tmp_path / "mine.csv") as f:
        table = list(csv.DictReader(f))
    assert {r["signal"] for r in table} == {"A0", "A1", "B0", "B1"}
    assert {r["controller"] for r in table} >= {"actuated", "max-pressure"} and len(table) == 12
    import cv2
    cap = cv2.VideoCapture(str(tmp_path / "mine.mp4"))
    frames = 0
    while cap.read()[0]:
        frames += 1
    assert frames == 1 + 120 // 5
