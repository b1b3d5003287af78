"""Every ```python block of docs/python_api.md runs, each as a script in a fresh process (libsumo holds
one simulation per process), from the repository root: the page cannot drift from the code."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "python_api.md"
BLOCKS = re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S)
pytestmark = pytest.mark.sumo


def test_the_page_has_its_examples():
    assert len(BLOCKS) >= 6


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_example_runs(index, tmp_path):
    script = tmp_path / f"example_{index}.py"
    script.write_text(BLOCKS[index])
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f"example {index} of {PAGE.name} failed:\n{BLOCKS[index]}\n{proc.stderr[-3000:]}"
    assert proc.stdout.strip() or "learn" in BLOCKS[index], "the example prints what it shows"
