"""Issue 22 with real processes: SIGTERM takes the Ctrl-C path (final checkpoint, `done` with why,
children stopped), and a learner's SIGKILL + --resume continues its counters and neither repeats nor
loses CSV rows. The faults that are
not about processes (a full disk, a reused folder, a corrupt checkpoint) are in test_rundir.py."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_faults import _actor_processes

from dist_tlc.events import read_events
from dist_tlc.host import read_csv
from dist_tlc.rundir import RunDir, load_checkpoint

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
TRAIN = [sys.executable, str(ROOT / "launch" / "train.py")]
QUICK = ["--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0", "--set", "train.tensorboard=false"]
pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def _wait_for(condition, seconds: float, what: str, proc: subprocess.Popen | None = None, poll_s: float = 0.05):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = condition()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"train.py exited ({proc.returncode}) before {what}: {proc.stderr.read()[-2000:]}")
        time.sleep(poll_s)
    pytest.fail(f"no {what} within {seconds:.0f} s")


def _updates_logged(run: Path) -> bool:
    rows = read_csv(run / "metrics.csv")
    return bool(rows) and int(rows[-1]["train/updates"]) > 0


def _alive(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) != "Z"
    except (OSError, IndexError):
        return False


@pytest.mark.parametrize("mode,target", [("debug", "learner"), ("2 workers", "learner")])
def test_sigterm_writes_a_final_checkpoint_and_a_done_event(tmp_path, mode, target):
    """`learner`: what docker stop or systemd's main-process kill does (the learner alone: its
    children are stopped by its stop broadcast); `group` (what scancel or a closing terminal does,
    every process of the run) works too but is not run here, to keep the suite short:
    `pytest tests/test_rundir_processes.py -k sigterm` with ("2 workers", "group") added."""
    run = tmp_path / "run"
    args = ["--debug"] if mode == "debug" else ["--workers", "2"]
    proc = subprocess.Popen([*TRAIN, "--config", str(SMOKE), *args, "--run-dir", str(run), *QUICK,
                             "--set", "train.checkpoint_every=1000000", "--set", "train.log_every_seconds=0.3"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for(lambda: _updates_logged(run), 120, "update in metrics.csv", proc)
        assert not RunDir(run, create=False).checkpoints()  # none yet: whatever is there after, SIGTERM wrote
        children = _actor_processes(proc.pid)
        assert len(children) == (0 if mode == "debug" else 2), children
        t0 = time.monotonic()
        if target == "group":
            os.killpg(proc.pid, signal.SIGTERM)
        else:
            os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signal.SIGTERM, err[-3000:]
    assert "Traceback" not in err and f"terminated (SIGTERM); continue with --resume {run}" in err
    final = load_checkpoint(RunDir(run).checkpoints()[-1])
    assert final["counters"]["updates"] > 0
    done = read_events(run, ["done"])
    assert len(done) == 1 and (done[0]["why"], done[0]["signal"]) == ("signal", "SIGTERM")
    assert done[0]["updates"] == final["counters"]["updates"]
    assert "terminated: writing a final checkpoint (SIGTERM)" in (run / "log.txt").read_text()
    assert not [c for c in children if _alive(c)]  # every child stopped
    assert not read_events(run, ["restart"])  # and none restarted while the run ended
    print(f"{mode}, SIGTERM to the {target}: exit {proc.returncode} {took:.1f} s after the signal, "
          f"final checkpoint at {final['counters']['updates']} updates")


def _csv_rows(run: Path) -> dict[str, int]:
    return {t: len(read_csv(run / f"{t}.csv")) for t in ("episodes", "metrics", "eval")}


def test_sigkill_of_the_learner_then_resume_rolls_the_csvs_back_and_continues_the_counters(tmp_path):
    """A 2-worker run's learner SIGKILLed past a checkpoint: its actors (and the fork server) notice
    and exit, and --resume continues the step counter from the checkpoint, neither repeating nor
    losing a CSV row (the rows after the checkpoint go to side files)."""
    from dist_tlc.tools.soak import descendants, process_table
    run = tmp_path / "run"
    every = 60  # ~1.5 s of updates between checkpoints here: a kill lands well away from the next one
    sets = [*QUICK, "--set", f"train.checkpoint_every={every}", "--set", "train.log_every_seconds=0.2"]
    proc = subprocess.Popen([*TRAIN, "--config", str(SMOKE), "--workers", "2", "--max-steps", "100000",
                             "--run-dir", str(run), *sets], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)

    def past_the_checkpoint() -> bool:
        """Rows of both tables the newest checkpoint does not have (what a kill now leaves behind), and
        the next checkpoint at least half a period away (so that it is not written before the kill)."""
        try:
            latest = json.loads((run / "checkpoints" / "latest.json").read_text())
            saved = load_checkpoint(run / "checkpoints" / latest["path"])
        except (OSError, ValueError):  # not written yet, or rotated away since latest.json was read
            return False
        metrics = read_csv(run / "metrics.csv")
        return (len(read_csv(run / "episodes.csv")) > saved["tables"]["episodes"]
                and len(metrics) > saved["tables"]["metrics"]
                and int(metrics[-1]["train/updates"]) - saved["counters"]["updates"] < every // 2)

    try:
        _wait_for(past_the_checkpoint, 120, "episodes past a checkpoint", proc)
        assert len(_actor_processes(proc.pid)) == 2
        children = [p.pid for p in descendants(process_table(), proc.pid)[1:]]  # the fork server too
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    before = _csv_rows(run)
    newest = RunDir(run).checkpoints()[-1]
    saved = load_checkpoint(newest)
    assert saved["counters"]["steps"] > 0
    past = {t: before[t] - saved["tables"][t] for t in before}
    assert past["episodes"] >= 1 and past["metrics"] >= 1, (before, saved["tables"])  # the kill left rows to roll back
    # orphaned actors (and the fork server) notice their parent is gone and exit
    _wait_for(lambda: not any(_alive(c) for c in children), 20, "exit of the orphaned children")
    resumed = subprocess.run([*TRAIN, "--resume", str(run), "--max-steps", str(saved["counters"]["steps"] + 200)],
                             cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    final = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
    assert final["steps"] >= saved["counters"]["steps"] + 200 and final["updates"] > saved["counters"]["updates"]
    assert "resuming from" in (run / "log.txt").read_text()
    episodes = read_csv(run / "episodes.csv")
    assert [int(r["episodes"]) for r in episodes] == list(range(1, len(episodes) + 1))  # none repeated, none missing
    assert len(episodes) > saved["tables"]["episodes"]
    times = [float(r["time_s"]) for r in read_csv(run / "metrics.csv")]
    assert times == sorted(times)
    for table, n in past.items():  # nothing lost: every row the kill left behind is in the side file
        side = read_csv(run / f"{table}.rolled_back.csv")
        assert len(side) == n and all(r["resumed_from"] == newest.name for r in side), table
    side = read_csv(run / "episodes.rolled_back.csv")
    assert [int(r["episodes"]) for r in side] == list(range(saved["tables"]["episodes"] + 1, before["episodes"] + 1))
    assert read_events(run, ["resume"])[-1]["rolled_back"] == {t: n for t, n in past.items() if n}


SLOW_THIRD_CHECKPOINT = """
import sys, time, torch
real, n = torch.save, [0]
def save(obj, f, *a, **k):  # the third checkpoint is half on disk when the SIGKILL comes
    n[0] += 1
    if n[0] == 3:
        f.write(b"\\0" * 65536)
        f.flush()
        print("WRITING", flush=True)
        time.sleep(120)
    return real(obj, f, *a, **k)
torch.save = save
from dist_tlc.commands.train import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigkill_during_a_checkpoint_write_loses_no_checkpoint(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_THIRD_CHECKPOINT, "--config", str(SMOKE), "--debug",
                             "--max-steps", "100000", "--run-dir", str(run), *QUICK, "--set", "train.checkpoint_every=1"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for(lambda: "WRITING" in proc.stdout.readline(), 120, "the third checkpoint write", proc)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    folder = run / "checkpoints"
    assert [p.name for p in folder.glob("*.tmp")] == [f"ckpt_000000003.pt.{proc.pid}.tmp"]  # the write it died in
    assert [load_checkpoint(p)["counters"]["updates"] for p in RunDir(run).checkpoints()] == [1, 2]
    assert json.loads((folder / "latest.json").read_text())["path"] == "ckpt_000000002.pt"
    resumed = subprocess.run([*TRAIN, "--resume", str(run), "--debug", "--max-steps", "40"], cwd=ROOT,
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    log = (run / "log.txt").read_text()
    assert f"removed ckpt_000000003.pt.{proc.pid}.tmp" in log and "resuming from ckpt_000000002.pt" in log
    assert not list(run.rglob("*.tmp")) and RunDir(run).checkpoints()[-1].name >= "ckpt_000000005.pt"
