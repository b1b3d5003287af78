"""The evaluation schedule alone (dist_tlc/eval_schedule.py): which epochs are requested, what goes
out on which channel, answers in any order, checkpoints/best.pt, and the progress line's part;
no learner, no transport, no simulation."""
from __future__ import annotations

import json

import numpy as np
import torch

from dist_tlc.books import Books, Clock
from dist_tlc.config import load_config
from dist_tlc.eval_schedule import EvalSchedule
from dist_tlc.events import evaluator_id, read_events
from dist_tlc.host import read_csv
from dist_tlc.rundir import RunDir
from dist_tlc.transport import Message
from dist_tlc.transport.messages import evaluator_channel

E0, E1 = evaluator_id(0), evaluator_id(1)


def _schedule(tmp_path, n: int = 2, **train):
    cfg = load_config(None, {"train.eval_every_episodes": 1, "train.best_metric": "mean_waiting_time",
                             **{f"train.{k}": v for k, v in train.items()}})
    rd = RunDir(tmp_path / "r")
    sent: list[tuple[str, Message]] = []
    books = Books(rd, echo=False, log_every_seconds=60.0, metric_names=())
    schedule = EvalSchedule(cfg, books, rd, "run-x", Clock(cfg.train), n, 3.0,
                            lambda msg, channel: sent.append((channel, msg)))
    return schedule, rd, sent


def _params(epoch: int) -> Message:
    return Message("params", "run-x", 0, 10 * epoch, meta={"eval_epoch": epoch, "steps": 40 * epoch},
                   arrays={"w": np.full(3, float(epoch), dtype=np.float32)})


def _answer(eid: int, epoch: int, waiting: float) -> Message:
    rows = [{"epoch": epoch, "mean_waiting_time": waiting, "mean_queue": 1.0, "mean_reward": -waiting,
             "mean_delay": waiting + 1.0, "params_elapsed_s": float(epoch)}]
    return Message("eval", "run-x", eid, 10 * epoch, meta={"epoch": epoch, "rows": rows, "seconds": 2.0})


def test_every_kth_epoch_is_requested_and_the_others_recorded(tmp_path):
    schedule, rd, sent = _schedule(tmp_path, n=1, eval_every_epochs=2)
    snapshots = []

    def snapshot_of(epoch):
        def take():
            snapshots.append(epoch)
            return _params(epoch)
        return take

    for epoch in (1, 2, 3):
        schedule.epoch_ended(epoch, snapshot_of(epoch))
    assert snapshots == [2]  # no parameters are copied for an epoch that is not requested
    schedule.send_due(now=0.0)
    assert [(ch, m.meta["eval_epoch"]) for ch, m in sent] == [(evaluator_channel(0), 2)]
    skipped = read_events(rd.path, ["eval_skipped"])
    assert [(e["epoch"], e["why"]) for e in skipped] == [(1, "not_requested"), (3, "not_requested")]
    assert schedule.unanswered() == [2] and schedule.text() == "no evaluation yet"
    assert "evaluating epochs 2, 4, ..." in (rd.path / "log.txt").read_text()


def test_answers_in_any_order_keep_the_history_sorted_and_the_earlier_best(tmp_path):
    schedule, rd, sent = _schedule(tmp_path)
    for epoch in (1, 2, 3, 4):  # two evaluators: 1 and 2 go out, 3 waits and is superseded by 4
        schedule.epoch_ended(epoch, lambda epoch=epoch: _params(epoch))
        schedule.send_due(now=0.1 * epoch)  # within repeat_seconds: nothing is sent twice
    assert sorted((ch, m.meta["eval_epoch"]) for ch, m in sent) == [(evaluator_channel(0), 1),
                                                                     (evaluator_channel(1), 2)]
    assert [(e["epoch"], e["why"], e["superseded_by"]) for e in read_events(rd.path, ["eval_skipped"])] == [
        (3, "evaluators_busy", 4)]
    assert schedule.answer(_answer(E1, 2, waiting=5.0)) is None
    assert schedule.best["epoch"] == 2
    assert schedule.answer(_answer(E0, 1, waiting=5.0)) is None
    assert schedule.best["epoch"] == 1  # a tie: the earlier epoch, whatever the arrival order
    assert schedule.answer(_answer(E0, 2, waiting=1.0)) == "eval_not_in_flight"  # a second answer: not recorded
    schedule.send_due(now=5.0)
    assert (sent[-1][0], sent[-1][1].meta["eval_epoch"]) in {(evaluator_channel(0), 4), (evaluator_channel(1), 4)}
    assert [h["epoch"] for h in schedule.history] == [1, 2]
    assert schedule.text() == "eval waiting time 5.00 s (epoch 2; best 5.00 s at epoch 1); 1 epoch skipped, evaluators busy"
    rows = read_csv(rd.path / "eval.csv")
    assert [(r["epoch"], r["evaluator"], r["time_s"], r["eval_seconds"]) for r in rows] == [
        ("2", "1", "2", "2"), ("1", "0", "1", "2")]
    best = json.loads((rd.path / "checkpoints" / "best.json").read_text())
    assert (best["epoch"], best["value"], best["param_version"], best["steps"]) == (1, 5.0, 10, 40)
    saved = torch.load(rd.path / "checkpoints" / "best.pt", weights_only=True)
    np.testing.assert_array_equal(saved["model"]["w"].numpy(), np.full(3, 1.0, dtype=np.float32))  # epoch 1's
    assert saved["run_id"] == "run-x" and saved["counters"]["eval_epoch"] == 1
    assert schedule.channels() == [evaluator_channel(0), evaluator_channel(1)]


def test_a_lost_evaluator_s_epoch_goes_to_the_other(tmp_path):
    schedule, rd, sent = _schedule(tmp_path)
    schedule.seen(E0, 11)
    schedule.seen(E1, 12)
    schedule.epoch_ended(1, lambda: _params(1))
    schedule.send_due(now=0.0)
    first = sent[-1][0]
    lost, other = (E0, E1) if first == evaluator_channel(0) else (E1, E0)
    schedule.seen(lost, 99)  # a new process under that id: what the old one held is lost
    schedule.send_due(now=0.1)
    assert sent[-1][0] == schedule.pool.channel(other) and sent[-1][1].meta["eval_epoch"] == 1
    assert "is a new process: epoch 1" in (rd.path / "log.txt").read_text()
    schedule.lost(other, down=True)
    schedule.send_due(now=0.2)
    assert sent[-1][0] == schedule.pool.channel(lost)  # back to the restarted one
    assert schedule.unanswered() == [1]


def test_a_result_without_the_metric_keeps_no_best(tmp_path):
    schedule, rd, _ = _schedule(tmp_path, n=1, best_metric="mean_delay")
    schedule.epoch_ended(1, lambda: _params(1))
    schedule.send_due(now=0.0)
    msg = _answer(E0, 1, waiting=3.0)
    del msg.meta["rows"][0]["mean_delay"]
    assert schedule.answer(msg) is None
    assert schedule.best == {} and not (rd.path / "checkpoints" / "best.pt").exists()
    assert schedule.text() == "last eval waiting 3.00 s (epoch 1)"
    assert [e["epoch"] for e in read_events(rd.path, ["eval"])] == [1]
