"""The run directory loses nothing (issue 22): a folder holds one run, resume continues only that
run, a checkpoint that does not restore falls back, a full disk or a learner error leaves every
earlier checkpoint intact, small JSON files are never torn, and CSV rows past the resumed
checkpoint move to a side file. In-process; the real-process faults are in test_rundir_processes.py."""
from __future__ import annotations

import errno
import json
from pathlib import Path

import pytest
import torch

from dist_tlc import atomic, wiring
from dist_tlc.config import load_config
from dist_tlc.events import read_events
from dist_tlc.host import read_csv
from dist_tlc.rundir import CheckpointError, RunDir, RunDirError, load_checkpoint

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
QUICK = {"train.algo": "a3c", "a3c.rollout_steps": 8, "train.eval_every_episodes": 0,
         "train.log_every_seconds": 600.0, "train.tensorboard": False}


def _state(updates: int, run_id: str = "r", config: str | None = None) -> dict:
    state = {"model": {"w": torch.full((3,), float(updates))}, "run_id": run_id,
             "counters": {"updates": updates, "steps": 8 * updates, "episodes": 0, "eval_epoch": 0}}
    if config is not None:
        state["config"] = config
    return state


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _no_tmp(folder: Path) -> list[Path]:
    return list(folder.rglob(f"*{atomic.TMP_SUFFIX}"))


def _disk_full_after(n: int, monkeypatch) -> None:
    """torch.save writes the first n checkpoints; each later one finds the disk full part-way."""
    real, calls = torch.save, []

    def save(obj, f, *a, **k):
        calls.append(1)
        if len(calls) > n:
            f.write(b"\0" * 4096)  # part of it reached the disk
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(obj, f, *a, **k)

    monkeypatch.setattr(torch, "save", save)


def test_a_folder_that_holds_a_run_is_refused_and_left_as_it_was(tmp_path, monkeypatch):
    cfg = load_config(SMOKE)
    _, rd, _ = wiring.open_run(cfg, tmp_path / "a", None)
    for updates in (20, 25, 30):
        rd.save_checkpoint(_state(updates, rd.run_id(), cfg.to_toml()), updates)
    before = _files(rd.path)
    with pytest.raises(RunDirError, match=r"already holds a run .*--resume") as e:
        wiring.open_run(load_config(SMOKE, {"train.seed": 2}), tmp_path / "a", None)
    assert "\n" not in str(e.value)
    assert _files(rd.path) == before  # not a byte changed: config.toml, run.json, every checkpoint
    # an empty folder, a missing one, and one holding no run's files (a soak's report folder) are fine
    (tmp_path / "empty").mkdir()
    (tmp_path / "other" / "soak").mkdir(parents=True)
    (tmp_path / "other" / "notes.txt").write_text("x")
    for path in (tmp_path / "empty", tmp_path / "new" / "deeper", tmp_path / "other"):
        assert wiring.open_run(cfg, path, None)[1].run_id()
    # of two runs that both saw an empty folder, the second one to write run.json is refused
    (tmp_path / "race").mkdir()
    monkeypatch.setattr("dist_tlc.rundir.run_files_in", lambda path: [])
    RunDir.claim(tmp_path / "race", "first")
    with pytest.raises(RunDirError, match="claimed this folder just now"):
        RunDir.claim(tmp_path / "race", "second")
    assert RunDir(tmp_path / "race").run_id() == "first"


def test_pruning_never_deletes_the_new_checkpoint_or_a_newer_numbered_one(tmp_path):
    rd = RunDir(tmp_path / "r")
    for updates in (20, 25, 30, 5, 10):  # what a second run into the folder used to do: 5 and 10 pruned at once
        assert rd.save_checkpoint(_state(updates), updates).is_file()
    assert [load_checkpoint(p)["counters"]["updates"] for p in rd.checkpoints()] == [5, 10, 20, 25, 30]
    latest = json.loads((rd.path / "checkpoints" / "latest.json").read_text())
    assert (rd.path / "checkpoints" / latest["path"]).is_file() and latest["updates"] == 10
    for updates in (40, 50, 60):  # one run, in order: the newest three are kept, as before
        rd.save_checkpoint(_state(updates), updates)
    assert [p.name for p in rd.checkpoints()] == [f"ckpt_{u:09d}.pt" for u in (40, 50, 60)]


def test_a_full_disk_leaves_no_tmp_and_the_earlier_checkpoints_intact(tmp_path, monkeypatch):
    rd = RunDir(tmp_path / "r")
    for updates in (10, 20):
        rd.save_checkpoint(_state(updates), updates)
    rd.save_best({**_state(20), "best": {"epoch": 1, "metric": "mean_waiting_time", "value": 3.0}})
    before = _files(rd.path / "checkpoints")
    _disk_full_after(0, monkeypatch)
    with pytest.raises(CheckpointError, match=r"disk full.*ckpt_000000010\.pt, ckpt_000000020\.pt") as e:
        rd.save_checkpoint(_state(30), 30)
    assert "\n" not in str(e.value)
    with pytest.raises(CheckpointError, match="disk full"):
        rd.save_best({**_state(30), "best": {"epoch": 2, "metric": "mean_waiting_time", "value": 1.0}})
    assert _files(rd.path / "checkpoints") == before and not _no_tmp(rd.path)
    monkeypatch.undo()
    assert [load_checkpoint(p)["counters"]["updates"] for p in rd.checkpoints()] == [10, 20]


def test_a_small_json_file_is_replaced_whole_or_not_at_all(tmp_path, monkeypatch):
    path = tmp_path / "best.json"
    atomic.write_json(path, {"value": 1})

    def fsync(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    with pytest.raises(OSError):
        atomic.write_json(path, {"value": 2, "padding": "x" * 10000})
    monkeypatch.undo()
    assert atomic.read_json(path) == {"value": 1} and not _no_tmp(tmp_path)
    with pytest.raises(FileExistsError):
        atomic.write_json(path, {"value": 3}, exclusive=True)
    assert atomic.read_json(path) == {"value": 1}


@pytest.mark.sumo
def test_a_full_disk_stops_the_learner_with_one_failed_event(tmp_path, monkeypatch):
    cfg = load_config(SMOKE, {**QUICK, "train.checkpoint_every": 1, "train.max_steps": 10**6})
    _, rd, _ = wiring.open_run(cfg, tmp_path / "run", None)
    _disk_full_after(2, monkeypatch)
    with pytest.raises(CheckpointError, match="disk full"):
        wiring.run_debug(cfg, rd, echo=False)
    monkeypatch.undo()
    assert [load_checkpoint(p)["counters"]["updates"] for p in rd.checkpoints()] == [1, 2]
    assert not _no_tmp(rd.path)
    failed = read_events(rd.path, ["failed"])
    assert len(failed) == 1 and "No space left" in failed[0]["error"] and failed[0]["emergency_checkpoint"] is None
    assert not read_events(rd.path, ["done"])


@pytest.mark.sumo
@pytest.mark.parametrize("poisoned", [False, True], ids=["consistent", "nan-parameters"])
def test_a_learner_error_writes_an_emergency_checkpoint_and_a_failed_event(tmp_path, monkeypatch, poisoned):
    from dist_tlc.algos.a3c import A3CLearnerCore
    cfg = load_config(SMOKE, {**QUICK, "train.checkpoint_every": 10**6, "train.max_steps": 10**6})
    _, rd, _ = wiring.open_run(cfg, tmp_path / "run", None)
    real = A3CLearnerCore.update

    def update(self):
        done = real(self)
        if self.updates >= 3:
            if poisoned:
                with torch.no_grad():
                    next(self.model.parameters()).fill_(float("nan"))
            raise RuntimeError("injected learner bug")
        return done

    monkeypatch.setattr(A3CLearnerCore, "update", update)
    with pytest.raises(RuntimeError, match="injected learner bug"):
        wiring.run_debug(cfg, rd, echo=False)
    monkeypatch.undo()
    failed = read_events(rd.path, ["failed"])
    assert len(failed) == 1 and failed[0]["error"] == "RuntimeError: injected learner bug"
    assert not read_events(rd.path, ["done"])
    if poisoned:  # nothing worth resuming from: no checkpoint rather than a NaN one
        assert failed[0]["emergency_checkpoint"] is None and not rd.checkpoints()
        assert "parameters are not finite" in (rd.path / "log.txt").read_text()
        return
    state = load_checkpoint(rd.checkpoints()[-1])
    assert failed[0]["emergency_checkpoint"] == rd.checkpoints()[-1].name
    assert state["emergency"] == "RuntimeError: injected learner bug" and state["counters"]["updates"] == 3
    steps = state["counters"]["steps"]
    cfg2, rd2, resume = wiring.open_run(load_config(rd.path / "config.toml", {"train.max_steps": steps + 16}),
                                        None, rd.path)
    again = wiring.run_debug(cfg2, rd2, resume, echo=False)
    assert again.core.updates > 3 and again.steps >= steps + 16
    assert "an emergency checkpoint written after: RuntimeError: injected" in (rd.path / "log.txt").read_text()


def test_resume_refuses_a_checkpoint_of_another_run_or_config(tmp_path):
    cfg = load_config(SMOKE)
    _, rd, _ = wiring.open_run(cfg, tmp_path / "a", None)
    own = rd.run_id()
    rd.save_checkpoint(_state(10, own, cfg.to_toml()), 10)
    # what config.RESUMABLE allows still changes on resume
    cfg2, _, resume = wiring.open_run(load_config(SMOKE, {"train.max_steps": 99}), None, rd.path)
    assert resume.path.name == "ckpt_000000010.pt" and cfg2.train.max_steps == 99
    rd.save_checkpoint(_state(20, "someone-else", cfg.to_toml()), 20)
    before = _files(rd.path)
    with pytest.raises(RunDirError, match="ckpt_000000020.pt belongs to run someone-else.*holds run " + own):
        wiring.open_run(cfg, None, rd.path)
    (rd.path / "checkpoints" / "ckpt_000000020.pt").unlink()
    rd.save_checkpoint(_state(30, own, load_config(SMOKE, {"a3c.lr": 0.5}).to_toml()), 30)
    before = _files(rd.path)
    with pytest.raises(RunDirError, match=r"another config .*a3c\.lr \(0\.5 in the checkpoint"):
        wiring.open_run(cfg, None, rd.path)
    assert _files(rd.path) == before  # refused before anything in the folder changed


@pytest.mark.sumo
def test_a_checkpoint_that_does_not_restore_falls_back_to_the_previous_one(tmp_path):
    cfg = load_config(SMOKE, {**QUICK, "train.max_steps": 16, "train.checkpoint_every": 1})
    _, rd, _ = wiring.open_run(cfg, tmp_path / "run", None)
    wiring.run_debug(cfg, rd, echo=False)
    good = rd.checkpoints()[-1]
    state = load_checkpoint(good)
    # newer than the good one: one that reads but whose model does not fit, one truncated, and a
    # temporary file a killed write left behind
    misfit = {**state, "model": {k: torch.zeros(1) for k in state["model"]}}
    rd.save_checkpoint(misfit, 98)
    rd.save_checkpoint(state, 99)
    newest = rd.checkpoints()[-1]
    newest.write_bytes(newest.read_bytes()[:200])
    (rd.path / "checkpoints" / "ckpt_000000100.pt.4242.tmp").write_bytes(b"half a checkpoint")
    steps = state["counters"]["steps"]
    cfg2, rd2, resume = wiring.open_run(load_config(SMOKE, {**QUICK, "train.max_steps": steps + 16}), None, rd.path)
    resumed = wiring.run_debug(cfg2, rd2, resume, echo=False)
    log = (rd.path / "log.txt").read_text()
    assert "ckpt_000000099.pt is unreadable" in log and "ckpt_000000098.pt does not restore (RuntimeError" in log
    assert f"resuming from {good.name}" in log and "removed ckpt_000000100.pt.4242.tmp" in log
    assert read_events(rd.path, ["resume"])[-1]["checkpoint"] == good.name
    assert resumed.steps >= steps + 16 and resumed.core.updates > state["counters"]["updates"]
    assert not _no_tmp(rd.path)
    # nothing that restores: one line, nothing started
    only = RunDir.claim(tmp_path / "misfit", "m")
    only.write_config(cfg)
    only.save_checkpoint({**misfit, "run_id": "m"}, 5)
    cfg3, rd3, resume = wiring.open_run(cfg, None, only.path)
    with pytest.raises(RunDirError, match="no checkpoint there restores"):
        wiring.run_debug(cfg3, rd3, resume, echo=False)


def test_rows_past_the_checkpoint_move_to_a_side_file(tmp_path):
    rd = RunDir(tmp_path / "r")
    for i in range(5):
        rd.append_row("episodes", {"episodes": i + 1, "seed": 100 + i})
    counts = rd.row_counts()
    assert counts == {"episodes": 5, "metrics": 0, "eval": 0}
    for i in range(5, 8):  # written after the checkpoint by a learner that then died
        rd.append_row("episodes", {"episodes": i + 1, "seed": 100 + i})
    later = RunDir(tmp_path / "r")  # the resumed learner's process
    assert later.row_count("episodes") == 8
    assert later.roll_back_tables(counts, "ckpt_000000042.pt") == {"episodes": 3}
    assert [r["episodes"] for r in later.read_rows("episodes")] == ["1", "2", "3", "4", "5"]
    side = read_csv(rd.path / "episodes.rolled_back.csv")
    assert [(r["episodes"], r["seed"], r["resumed_from"]) for r in side] == [
        ("6", "105", "ckpt_000000042.pt"), ("7", "106", "ckpt_000000042.pt"), ("8", "107", "ckpt_000000042.pt")]
    later.append_row("episodes", {"episodes": 6, "seed": 200})
    assert [r["episodes"] for r in later.read_rows("episodes")] == ["1", "2", "3", "4", "5", "6"]
    assert later.row_counts()["episodes"] == 6
    assert later.roll_back_tables(later.row_counts(), "ckpt_000000043.pt") == {}  # nothing past it: untouched


def test_a_torn_best_json_does_not_let_a_worse_epoch_replace_best_pt(tmp_path):
    from dist_tlc.transport import InProcHub
    cfg = load_config(SMOKE, {**QUICK, "train.best_metric": "mean_waiting_time"})
    rd = RunDir(tmp_path / "r")

    def learner():
        return wiring.make_learner(cfg, InProcHub("r").learner_side(), rd, "r", echo=False)

    first = learner()
    sent = first._params_message(stop=False)
    assert first.evaluation.keep_if_best({"epoch": 1, "mean_waiting_time": 10.0}, 1, sent)
    best_pt = (rd.path / "checkpoints" / "best.pt").read_bytes()
    for torn in ('{"epoch": 1, "met', None):  # a torn best.json, then none at all
        if torn is None:
            (rd.path / "checkpoints" / "best.json").unlink()
        else:
            (rd.path / "checkpoints" / "best.json").write_text(torn)
        second = learner()
        assert second.best["value"] == 10.0  # read from best.pt itself
        assert not second.evaluation.keep_if_best({"epoch": 2, "mean_waiting_time": 20.0}, 1, sent)
        assert (rd.path / "checkpoints" / "best.pt").read_bytes() == best_pt
    assert "took the best score from best.pt" in (rd.path / "log.txt").read_text()
    assert second.evaluation.keep_if_best({"epoch": 3, "mean_waiting_time": 5.0}, 1, sent)  # a better one still does
    assert json.loads((rd.path / "checkpoints" / "best.json").read_text())["epoch"] == 3


@pytest.mark.sumo
def test_a_full_disk_is_one_line_and_keeps_the_earlier_checkpoints(tmp_path, monkeypatch, capsys):
    from dist_tlc.commands.train import main
    _disk_full_after(2, monkeypatch)
    run = tmp_path / "run"
    code = main(["--config", str(SMOKE), "--debug", "--max-steps", "100000", "--run-dir", str(run),
                 "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0",
                 "--set", "train.tensorboard=false", "--set", "train.checkpoint_every=1"])
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("error: cannot write") and "(disk full)" in err and "earlier checkpoints are intact" in err
    checkpoints = RunDir(run).checkpoints()
    assert [load_checkpoint(p)["counters"]["updates"] for p in checkpoints] == [1, 2]
    assert json.loads((run / "checkpoints" / "latest.json").read_text())["path"] == checkpoints[-1].name
    assert not _no_tmp(run)


@pytest.mark.sumo
def test_the_cli_refuses_to_mix_runs_and_resumes_past_a_corrupt_checkpoint(tmp_path, capsys):
    from dist_tlc.commands.train import main
    run = tmp_path / "run"
    quick = ["--debug", "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0",
             "--set", "train.tensorboard=false"]
    assert main(["--config", str(SMOKE), "--max-steps", "48", "--run-dir", str(run), *quick,
                 "--set", "train.checkpoint_every=1"]) == 0
    files = _files(run)
    capsys.readouterr()
    # a second run into the same folder: refused with one line, before it writes anything
    assert main(["--config", str(SMOKE), "--max-steps", "16", "--run-dir", str(run), *quick, "--set", "train.seed=9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"continue it with --resume {run}" in err
    assert _files(run) == files
    # config.toml that is not the checkpoints' config (the reviewer's "config.toml is B's")
    config = run / "config.toml"
    text = config.read_text()
    config.write_text(text.replace("lr = ", "lr = 0.5  # was ", 1))
    assert main(["--resume", str(run), *quick]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "written under another config" in err and "0.5 in config.toml" in err
    assert _files(run) == {**files, "config.toml": config.read_bytes()}  # refused: nothing else changed
    config.write_text(text)
    # a corrupt newest checkpoint: the resume goes on from the one before it, and says so
    checkpoints = RunDir(run).checkpoints()
    checkpoints[-1].write_bytes(b"garbage" * 100)
    steps = load_checkpoint(checkpoints[-2])["counters"]["steps"]
    assert main(["--resume", str(run), *quick, "--max-steps", str(steps + 32)]) == 0
    log = (run / "log.txt").read_text()
    assert f"{checkpoints[-1].name} is unreadable" in log and f"resuming from {checkpoints[-2].name}" in log
    assert load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["steps"] >= steps + 32


def test_the_soak_reads_the_metrics_as_the_learners_wrote_them(tmp_path):
    """A resumed learner takes the rows past its checkpoint out of metrics.csv; the soak, which
    measures what each learner kill cost from those rows, puts them back where they were."""
    from dist_tlc.tools.soak import metrics_as_written, run_events
    rd = RunDir(tmp_path / "r")

    def segment(seg: int, times: list[float]) -> None:
        for t in times:
            rd.append_row("metrics", {"time_s": t, "train/steps": 10 * t, "seg": seg})

    segment(0, [1, 2, 3, 4, 5])  # killed; its last checkpoint had 3 rows
    rd.event("resume", checkpoint="c3.pt", steps=30, updates=3, rolled_back=rd.roll_back_tables({"metrics": 3}, "c3.pt"))
    segment(1, [3.5, 4.5, 5.5, 6.5])  # killed; its last checkpoint had 5 rows
    rd.event("resume", checkpoint="c5.pt", steps=45, updates=5, rolled_back=rd.roll_back_tables({"metrics": 5}, "c5.pt"))
    segment(2, [5.2, 6.2])
    assert [r["time_s"] for r in rd.read_rows("metrics")] == ["1", "2", "3", "3.5", "4.5", "5.2", "6.2"]
    written, moved = metrics_as_written(rd.path, run_events(read_events(rd.path))["resumes"])
    assert [(r["seg"], r["time_s"]) for r in written] == [(0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (1, 3.5), (1, 4.5),
                                                         (1, 5.5), (1, 6.5), (2, 5.2), (2, 6.2)]
    assert moved == [2, 2]
