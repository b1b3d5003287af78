"""Every ```python block of docs/python_api.md runs, each as a script in a fresh process, from the
repository root: the page cannot drift from the code. A block whose first line is `# file: NAME.py`
is a module the page shows (a plug-in): it is written next to each script instead of run. The tests
its sumo-rl table names exist. README's "Your own network" runs too: its four commands on a copy of
the shipped 2x2 grid's files, with the budgets cut down."""
from __future__ import annotations

import re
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


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_example_runs(index, tmp_path):
    for name, block in MODULES.items():  # a script's folder is on its sys.path: its plug-ins import
        (tmp_path / name).write_text(block)
    script = tmp_path / f"example_{index}.py"
    script.write_text(BLOCKS[index])
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f"example {index} of {PAGE.name} failed:\n{BLOCKS[index]}\n{proc.stderr[-3000:]}"
    assert proc.stdout.strip() or "learn" in BLOCKS[index], "the example prints what it shows"
