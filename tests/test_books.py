"""The run's books alone (dist_tlc/books.py): budgets and the progress line's share and time left,
drop counts and their log lines, episodes.csv / eval.csv / metrics.csv rows, the throttled line."""
from __future__ import annotations

import dataclasses

import pytest

from dist_tlc import books as books_module
from dist_tlc.books import EPISODE_COLUMNS, Books, Clock, Drops, Progress, mean_of
from dist_tlc.config import load_config
from dist_tlc.host import read_csv
from dist_tlc.rundir import RunDir


class FakeTime:
    def __init__(self, now: float = 1000.0):
        self.now = now

    def monotonic(self) -> float:
        return self.now


@pytest.fixture
def clock_time(monkeypatch):
    fake = FakeTime()
    monkeypatch.setattr(books_module, "time", fake)
    return fake


def _train(**kw):
    return dataclasses.replace(load_config(None).train, **kw)


def test_the_clock_spends_the_budget_that_runs_out_first(clock_time):
    clock = Clock(_train(max_steps=1000, max_minutes=10.0))
    assert clock.text(0) == " | 0% of 1000 steps" and not clock.reached(0)
    clock_time.now += 60.0  # 10% of the minutes, 25% of the steps: the steps run out first
    assert clock.text(250) == " | 25% of 1000 steps, ~3 min left"
    assert not clock.reached(999) and clock.reached(1000)
    clock_time.now += 540.0
    assert clock.reached(10) and clock.text(10) == " | 100% of 10 min"
    assert Clock(_train(max_steps=0, max_minutes=0.0)).text(5) == ""


def test_a_resumed_clock_counts_the_earlier_segments_and_this_ones_pace(clock_time):
    clock = Clock(_train(max_steps=0, max_minutes=10.0), elapsed_before=300.0)  # half spent before
    assert clock.elapsed == 300.0 and clock.text(0) == " | 50% of 10 min"  # no pace yet: no time left
    clock_time.now += 60.0
    assert clock.elapsed == 360.0 and clock.text(0) == " | 60% of 10 min, ~4 min left"
    steps = Clock(_train(max_steps=100, max_minutes=0.0), steps=50)
    clock_time.now += 30.0
    assert steps.text(75) == " | 75% of 100 steps, ~30 s left"
    near = Clock(_train(max_steps=1000, max_minutes=0.0))
    assert near.text(996).startswith(" | 99% of 1000 steps")  # floored: not 100% while steps are left
    assert near.text(1000) == " | 100% of 1000 steps"


def test_drops_are_counted_by_reason_and_logged_at_powers_of_ten(tmp_path):
    rd = RunDir(tmp_path / "r")
    drops = Drops(Books(rd, echo=False, log_every_seconds=1.0, metric_names=()))
    for _ in range(12):
        drops.add("stale", 1, "gradients from actor 0")
    drops.add_transport({"bad_header": 3})
    drops.add_transport({"bad_header": 3})  # the transport's running count: nothing new
    drops.add_transport({"bad_header": 5, "other_run": 0})
    assert drops.counts == {"stale": 12, "bad_header": 5}
    log = (rd.path / "log.txt").read_text()
    assert log.count("gradients from actor 0: stale") == 2  # the 1st and the 10th
    assert "messages the transport refused: bad_header (x3 so far)" in log
    assert "(x5 so far)" not in log


def test_episode_and_eval_rows(tmp_path):
    rd = RunDir(tmp_path / "r")
    books = Books(rd, echo=False, log_every_seconds=1.0, metric_names=())
    ep = {"seed": 7, "mean_queue": 1.5, "mean_reward": -2.0, "episode_index": 3, "not_a_column": 1}
    books.episode({"episodes": 1, "steps": 40, "updates": 2, "actor_id": 0, "param_version": 1}, ep)
    rows = read_csv(rd.path / "episodes.csv")
    assert list(rows[0]) == ["episodes", "steps", "updates", "actor_id", "param_version", *EPISODE_COLUMNS]
    assert (rows[0]["seed"], rows[0]["mean_queue"], rows[0]["teleports"]) == ("7", "1.5", "")
    assert list(books.recent) == [ep]
    evals = [{"epoch": 2, "mean_waiting_time": 3.0, "params_elapsed_s": 12.5}, {"epoch": 2, "mean_waiting_time": 5.0}]
    assert books.eval_rows(evals, 1.234, {"evaluator": 1}, elapsed=20.004) == 20.0
    out = read_csv(rd.path / "eval.csv")
    assert [(r["time_s"], r["eval_seconds"], r["evaluator"]) for r in out] == [("12.5", "1.23", "1"),
                                                                              ("20", "1.23", "1")]
    assert mean_of(evals, "mean_waiting_time") == 4.0 and mean_of(evals, "mean_delay") == ""


def test_the_progress_row_and_line(tmp_path, clock_time, capsys):
    rd = RunDir(tmp_path / "r")
    books = Books(rd, echo=True, log_every_seconds=10.0, metric_names=("loss/x",), steps=100, updates=4)
    assert not books.progress_due(clock_time.now + 9.0) and books.progress_due(clock_time.now + 10.0)
    for reward in (-1.0, -3.0):
        books.episode({"episodes": 1}, {"mean_reward": reward})
    clock_time.now += 10.0
    row = books.progress(clock_time.now, Progress(
        elapsed=50.0, steps=300, episodes=2, updates=24, dropped={"stale": 2, "duplicate": 1}, core={"loss/x": 0.5},
        last_eval={"epoch": 3, "mean_waiting_time": 7.0}, budget=" | 30% of 1000 steps", evaluation="eval x"))
    assert (row["perf/steps_per_s"], row["perf/updates_per_s"]) == (20.0, 2.0)  # since the mark: 200 steps in 10 s
    assert (row["train/dropped"], row["train/dropped_stale"], row["train/mean_reward"]) == (3, 2, -2.0)
    assert (row["eval/epoch"], row["eval/mean_waiting_time"], row["eval/mean_delay"]) == (3, 7.0, "")
    assert "steps 300 (20.0/s) | episodes 2 | updates 24 (2.0/s) | 30% of 1000 steps | eval x" in capsys.readouterr().out
    first = read_csv(rd.path / "metrics.csv")[0]
    assert list(first)[:8] == ["time_s", "train/steps", "train/episodes", "train/updates", "perf/steps_per_s",
                               "perf/updates_per_s", "train/dropped", "train/dropped_stale"]
    assert "loss/x" in first and "eval/mean_delay" in first and "train/mean_delay" in first  # columns from row one
    assert not books.progress_due(clock_time.now + 1.0)


def test_a_throttled_line_reaches_the_terminal_once_per_interval(tmp_path, clock_time, capsys):
    rd = RunDir(tmp_path / "r")
    books = Books(rd, echo=True, log_every_seconds=60.0, metric_names=())
    for i in range(3):
        books.log_throttled(f"eval epoch {i}")
        clock_time.now += 20.0
    books.log_throttled("eval epoch 3")  # 60 s after the first
    out = capsys.readouterr().out
    assert "eval epoch 0" in out and "eval epoch 3" in out and "epoch 1" not in out and "epoch 2" not in out
    assert all(f"eval epoch {i}" in (rd.path / "log.txt").read_text() for i in range(4))
    quiet = Books(rd, echo=False, log_every_seconds=60.0, metric_names=())
    quiet.log_throttled("eval epoch 9")
    quiet.log("a line")
    assert capsys.readouterr().out == ""
