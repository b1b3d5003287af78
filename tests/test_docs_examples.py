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
def test_readmes_your_own_network_runs_its_four_commands(tmp_path, monkeypatch, capsys):
    """The section's config, with the files it names copied from the shipped 2x2 grid (net and route
    file, as sumo-rl's networks come), and its commands as written; only the budgets are cut: 120 s
    episodes, 1 episode per evaluation, 6 s of training (its final checkpoint is what the evaluations read). The training is `python -m dist_tlc` in its
    own process; the evaluations are the same entry point (`dist-tlc` is commands.cli:main) called in
    this one, the first while the training runs (it does not read the run), to save three
    interpreters' start and the training's wall time."""
    from dist_tlc.commands import cli
    import torch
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
    cut = [re.sub(r"--episodes \d+", "--episodes 1", line.replace("--max-minutes 30", "--max-minutes 0.1"))
           for line in lines]
    runs = [shlex.split(line)[1:] for line in cut]
    assert [args[0] for args in runs] == ["evaluate", "train", "evaluate", "evaluate"]
    assert "runs/mine" in runs[1] and not any("runs/mine" in a for a in runs[0])  # the first does not read the run
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["dist-tlc"])  # cli.main names argparse's prog there
    threads = torch.get_num_threads()  # evaluating a checkpoint sets one torch thread: this process's, given back

    def in_process(line: str, args: list[str]) -> None:
        rc = cli.main(args)
        assert rc == 0, f"{line}\n{capsys.readouterr().err[-3000:]}"

    with open(tmp_path / "train.err", "w") as err:  # a file, not a pipe nobody reads while the first one runs
        train = subprocess.Popen([sys.executable, "-m", "dist_tlc", *runs[1]], cwd=tmp_path, stdout=subprocess.DEVNULL,
                                 stderr=err)
    try:
        in_process(cut[0], runs[0])
        assert train.wait(timeout=300) == 0, f"{cut[1]}\n{(tmp_path / 'train.err').read_text()[-3000:]}"
    finally:
        if train.poll() is None:
            train.kill()
    try:
        for line, args in zip(cut[2:], runs[2:]):
            in_process(line, args)
    finally:
        torch.set_num_threads(threads)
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
