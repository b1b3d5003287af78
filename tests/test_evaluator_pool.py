"""Evaluation that keeps up, end to end (the learner, dist_tlc/eval_schedule.py and the evaluator
processes; the schedule alone is in test_eval_schedule.py): a pool of evaluators
(train.evaluators), each epoch handed to one free evaluator on its own channel, and evaluation
every k epochs (train.eval_every_epochs), with eval.csv and events.jsonl saying which epochs were
skipped and which were never requested."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import torch

from dist_tlc.config import ConfigError, load_config
from dist_tlc.events import evaluator_id, evaluator_index, is_evaluator, process_name, read_events
from dist_tlc.host import read_csv
from dist_tlc.eval_schedule import EvalPool
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.transport import InProcHub, Message
from dist_tlc.transport.messages import channel_topic, evaluator_channel
from dist_tlc.wiring import make_learner, run_debug

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
E0, E1, E2 = evaluator_id(0), evaluator_id(1), evaluator_id(2)


def _req(epoch: int) -> Message:
    return Message("params", "run-x", 0, 10 * epoch, meta={"eval_epoch": epoch})


# ------------------------------------------------------------------ ids, names, channels
def test_evaluator_ids_names_and_channels_never_collide():
    ids = [evaluator_id(i) for i in range(12)]
    assert ids[0] == -1 and all(evaluator_index(e) == i for i, e in enumerate(ids))
    assert evaluator_index(0) is None and evaluator_index(7) is None  # actors
    assert all(map(is_evaluator, ids)) and not is_evaluator(0) and not is_evaluator(7)
    names = [process_name(e) for e in ids]
    assert names[0] == "dtlc-evaluator" and len(set(names)) == 12 and all(len(n) <= 15 for n in names)
    assert process_name(evaluator_id(12345)) == "dtlc-eval-12345"
    topics = [channel_topic(evaluator_channel(i)) for i in range(12)] + [channel_topic("actors")]
    # ZeroMQ SUB matches by prefix: no topic may start another one ("e1" vs "e10")
    assert not [(a, b) for a in topics for b in topics if a != b and b.startswith(a)]
    assert channel_topic("evaluator") == channel_topic(evaluator_channel(0))
    for bad in ("evaluator/0", "evaluator/01", "evaluator/-1", "evaluator/x", "evaluators"):
        with pytest.raises(ValueError, match="channel"):
            channel_topic(bad)


def test_config_checks_the_two_fields():
    assert (load_config(None).train.evaluators, load_config(None).train.eval_every_epochs) == (1, 1)
    for key, value in (("train.evaluators", 0), ("train.evaluators", 65), ("train.eval_every_epochs", 0)):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_config(None, {key: value})


# ------------------------------------------------------------------ the assignment logic, no processes
def test_pool_gives_each_epoch_to_one_free_evaluator_and_repeats_it_to_that_one():
    pool = EvalPool([E0, E1], repeat_seconds=3.0)
    assert pool.submit(1, _req(1)) is None
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.0)] == [(E0, 1)]
    pool.submit(2, _req(2))
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.5)] == [(E1, 2)]  # not E0: it is busy
    pool.submit(3, _req(3))
    assert pool.due(1.0) == []  # both busy: epoch 3 waits
    assert pool.submit(4, _req(4)) == 3  # newest wins: 3 is skipped, never sent to anyone
    assert 3 not in pool.requests
    assert pool.due(2.9) == []
    # unanswered for repeat_seconds: sent again, to the same evaluator only
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(3.0)] == [(E0, 1)]
    assert pool.due(3.2) == []
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(3.5)] == [(E1, 2)]
    # E1 answers first (out of order): it is free and takes the waiting epoch 4
    assert pool.result(E1, 2).param_version == 20
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(3.6)] == [(E1, 4)]
    assert pool.result(E1, 2) is None  # a second answer for 2 is not recorded again
    assert pool.result(0, 1) is None  # nor an "answer" from an actor's id
    assert pool.result(E0, 1).param_version == 10
    assert pool.free() == [E0] and pool.evaluated == Counter({E1: 1, E0: 1})


def test_pool_spreads_work_and_prefers_evaluators_it_has_heard_from():
    pool = EvalPool([E0, E1, E2], repeat_seconds=3.0)
    pool.seen(E2, incarnation=7)  # E2 is up, the others still starting
    pool.submit(1, _req(1))
    assert [e for e, _ in pool.due(0.0)] == [E2]
    pool.result(E2, 1)
    for e, inc in ((E0, 5), (E1, 6)):
        pool.seen(e, inc)
    got = []
    for epoch in (2, 3, 4, 5):  # each answered at once: the one idle longest gets the next
        pool.submit(epoch, _req(epoch))
        (eid, _), = pool.due(float(epoch))
        got.append(eid)
        pool.result(eid, epoch)
    assert got == [E0, E1, E2, E0]


def test_pool_reassigns_the_request_of_a_restarted_or_lost_evaluator():
    pool = EvalPool([E0, E1], repeat_seconds=3.0)
    pool.submit(1, _req(1))
    pool.due(0.0)  # -> E0, before it was ever heard from
    assert pool.seen(E0, incarnation=100) is None  # its first word: the process it went to...
    # ...which may have subscribed after the request went out: it gets it again at once
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.05)] == [(E0, 1)]
    assert pool.due(0.06) == []
    pool.seen(E1, incarnation=200)
    pool.submit(2, _req(2))
    assert [e for e, _ in pool.due(0.1)] == [E1]  # heard from: no repeat when it first speaks again
    assert pool.seen(E1, incarnation=200) is None and pool.due(0.15) == []
    # E0 answers as a new process (restarted, and nobody told us): epoch 1 is lost with the old one
    assert pool.seen(E0, incarnation=101) == 1
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.2)] == [(E0, 1)]  # re-assigned, not skipped
    assert pool.seen(E0, incarnation=100) is None  # a late message of the dead process changes nothing
    assert pool.assigned[E0].incarnation == 101
    # the supervisor restarts E1: epoch 2 goes to the next free evaluator, the requeued epoch first
    pool.submit(3, _req(3))
    assert pool.lost(E1) == 2
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.3)] == [(E1, 2)]  # E1 (new process) is free
    assert pool.seen(E1, incarnation=201) is None  # adopted: the assignment went to the new process
    assert pool.seen(E1, incarnation=200) is None  # the retired one is ignored
    # E1 is left down: its epoch goes to E0 once free, before the fresh epoch 3, and E1 gets nothing more
    assert pool.lost(E1, down=True) == 2
    assert pool.due(0.4) == []  # E0 still busy with 1
    assert pool.result(E0, 1) is not None
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.5)] == [(E0, 2)]
    pool.result(E0, 2)
    assert [(e, m.meta["eval_epoch"]) for e, m in pool.due(0.6)] == [(E0, 3)]
    assert E1 not in pool.free() and not pool.requeued


def test_pool_answer_from_the_first_evaluator_after_all_cancels_the_reassignment():
    pool = EvalPool([E0, E1], repeat_seconds=3.0)
    pool.submit(1, _req(1))
    pool.due(0.0)  # -> E0
    pool.seen(E0, 100)
    pool.lost(E0)  # killed as silent; its answer was already on its way
    assert [e for e, _ in pool.due(0.1)] == [E1]
    assert pool.result(E0, 1) is not None  # the first answer counts (same parameters)
    assert pool.result(E1, 1) is None  # the second is dropped
    assert not pool.assigned and pool.free() == [E0, E1]  # both free; E0 idle longest


# ------------------------------------------------------------------ the learner with two evaluators, in-process
def _episode(seq: int) -> Message:
    return Message("episode", "run-x", 0, 0, meta={"seq": seq, "incarnation": 1, "episode_index": seq - 1,
                                                    "mean_waiting_time": 1.0, "mean_queue": 0.5,
                                                    "mean_reward": -0.1})


def _answer(request: Message, eid: int, seq: int, waiting: float, incarnation: int | None = None) -> Message:
    epoch = request.meta["eval_epoch"]
    rows = [{"controller": "a3c", "seed": 1_000_000, "mean_waiting_time": waiting, "mean_queue": waiting / 10,
             "mean_reward": -waiting, "mean_delay": waiting + 1, "epoch": epoch, "param_version": request.param_version,
             "train_steps": 0, "train_episodes": epoch, "params_elapsed_s": float(epoch)}]
    return Message("eval", "run-x", eid, request.param_version,
                   meta={"seq": seq, "incarnation": incarnation or 1000 - eid, "epoch": epoch, "rows": rows,
                         "seconds": 1.0})


@pytest.mark.sumo
def test_learner_two_evaluators_out_of_order_results_history_best_and_skips(tmp_path):
    cfg = load_config(SMOKE, {"train.eval_every_episodes": 1, "train.evaluators": 2,
                              "train.best_metric": "mean_waiting_time", "train.log_every_seconds": 60.0})
    hub = InProcHub("run-x")
    rundir = RunDir(tmp_path / "r")
    learner = make_learner(cfg, hub.learner_side(), rundir, "run-x", echo=False)
    ev0, ev1 = hub.actor_side(E0, channel=evaluator_channel(0)), hub.actor_side(E1, channel=evaluator_channel(1))
    requests = {}
    for seq in (1, 2, 3, 4):  # epochs 1..4 end; the parameters move between them
        with torch.no_grad():
            for p in learner.core.model.parameters():
                p.add_(0.01 * seq)
        learner.handle(_episode(seq))
        for ev in (ev0, ev1):
            m = ev.poll_params()
            if m is not None:
                requests[m.meta["eval_epoch"]] = (ev, m)
    # epoch 1 -> evaluator 0, 2 -> evaluator 1, 3 waited and was superseded by 4 (both busy)
    assert {e: ev for e, (ev, _) in requests.items()} == {1: ev0, 2: ev1}
    skipped = read_events(rundir.path, ["eval_skipped"])
    assert [(s["epoch"], s["why"], s["superseded_by"]) for s in skipped] == [(3, "evaluators_busy", 4)]

    # results arrive out of order: epoch 2 first, then 1 with the same score (the earlier epoch wins the tie)
    learner.handle(_answer(requests[2][1], E1, 1, waiting=5.0))
    learner.request_eval()
    nxt = ev1.poll_params()  # evaluator 1 is free again and gets the waiting epoch 4
    assert nxt is not None and nxt.meta["eval_epoch"] == 4 and ev0.poll_params() is None
    assert learner.best["epoch"] == 2
    learner.handle(_answer(requests[1][1], E0, 1, waiting=5.0))
    assert learner.best["epoch"] == 1  # tie: the earlier epoch, whatever the arrival order
    learner.handle(_answer(requests[2][1], E0, 2, waiting=1.0))  # a second answer for 2: dropped
    assert learner.dropped["eval_not_in_flight"] == 1
    learner.handle(_answer(nxt, E1, 2, waiting=7.0))
    assert [h["epoch"] for h in learner.eval_history] == [1, 2, 4]  # sorted by epoch, not by arrival
    assert "(epoch 4; best 5.00 s at epoch 1); 1 epoch skipped, evaluators busy" in learner.evaluation.text()

    rows = read_csv(rundir.path / "eval.csv")
    assert [(int(r["epoch"]), int(r["evaluator"])) for r in rows] == [(2, 1), (1, 0), (4, 1)]
    assert "eval_every_epochs" not in rows[0]  # k = 1: that column only exists when it says something
    best = json.loads((rundir.path / "checkpoints" / "best.json").read_text())
    assert (best["epoch"], best["value"], best["param_version"]) == (1, 5.0, requests[1][1].param_version)
    saved = torch.load(rundir.path / "checkpoints" / "best.pt", weights_only=True)["model"]
    for name, value in requests[1][1].arrays.items():  # best.pt holds epoch 1's parameters, not 2's or the learner's
        np.testing.assert_array_equal(saved[name].numpy(), value)
    assert any(not np.array_equal(requests[1][1].arrays[n], requests[2][1].arrays[n]) for n in saved)

    # epoch 5 goes to evaluator 0 (idle longest); the supervisor restarts it: epoch 5 goes to evaluator 1
    learner.handle(_episode(5))
    held = ev0.poll_params()
    assert held is not None and held.meta["eval_epoch"] == 5 and ev1.poll_params() is None
    learner.evaluator_lost(E0)
    learner.request_eval()
    again = ev1.poll_params()
    assert again is not None and again.meta["eval_epoch"] == 5 and learner.evals.assigned[E1].epoch == 5
    assert E0 not in learner.evals.assigned
    learner.finish()
    done = read_events(rundir.path, ["done"])[-1]
    assert done["eval_unanswered"] == [5]
    assert ev0.poll_params().meta["stop"] and ev1.poll_params().meta["stop"]  # the stop reaches every evaluator


@pytest.mark.sumo
def test_at_the_budget_the_learner_waits_for_the_evaluation_running_and_applies_no_more_work(tmp_path):
    cfg = load_config(SMOKE, {"train.eval_every_episodes": 1, "train.log_every_seconds": 60.0})
    hub = InProcHub("run-x")
    rundir = RunDir(tmp_path / "r")
    learner = make_learner(cfg, hub.learner_side(), rundir, "run-x", echo=False)
    ev0, actor = hub.actor_side(E0, channel=evaluator_channel(0)), hub.actor_side(0)
    t0 = time.monotonic()
    learner.await_evaluations(30.0)  # nothing running: no wait
    assert time.monotonic() - t0 < 1.0
    learner.handle(_episode(1))
    request = ev0.poll_params()
    assert request is not None and request.meta["eval_epoch"] == 1
    t0 = time.monotonic()
    learner.await_evaluations(0.3)  # no answer: the wait ends at its limit, and epoch 1 is still out
    assert 0.3 <= time.monotonic() - t0 < 5.0 and learner.evaluation.in_flight() == {1}
    actor.send(_episode(2))  # past the budget: read, not applied
    ev0.send(_answer(request, E0, 1, waiting=4.0))
    learner.await_evaluations(30.0)
    assert [h["epoch"] for h in learner.eval_history] == [1] and learner.best["epoch"] == 1
    assert learner.episodes == 1 and not learner.evaluation.in_flight()


# ------------------------------------------------------------------ every k epochs (debug mode, one in-process evaluator)
@pytest.mark.sumo
def test_eval_every_two_epochs_evaluates_even_epochs_and_marks_the_others(tmp_path):
    from dist_tlc.tools.report import load_run
    cfg = load_config(SMOKE, {"train.algo": "a3c", "train.runs_dir": str(tmp_path), "train.eval_every_episodes": 1,
                              "train.eval_every_epochs": 2, "train.max_steps": 220, "train.log_every_seconds": 60.0,
                              "a3c.rollout_steps": 8, "env.observation": "vector", "train.tensorboard": False})
    rundir = RunDir(tmp_path / "run")
    rundir.write_config(cfg)
    learner = run_debug(cfg, rundir, echo=False)
    assert learner.eval_epoch >= 5, learner.eval_epoch  # 40 decisions an episode, an epoch each
    rows = read_csv(rundir.path / "eval.csv")
    evaluated = sorted({int(r["epoch"]) for r in rows})
    assert evaluated and all(e % 2 == 0 for e in evaluated), evaluated
    assert evaluated == list(range(2, evaluated[-1] + 1, 2))  # in debug mode nothing requested is skipped
    assert {r["eval_every_epochs"] for r in rows} == {"2"}  # a reader of eval.csv sees the schedule
    events = read_events(rundir.path)
    not_requested = sorted(e["epoch"] for e in events if e["event"] == "eval_skipped")
    assert not_requested == list(range(1, learner.eval_epoch + 1, 2))
    assert {e["why"] for e in events if e["event"] == "eval_skipped"} == {"not_requested"}
    assert sorted(e["epoch"] for e in events if e["event"] == "eval") == evaluated
    run = load_run(rundir.path)  # the report's learning curve reads the gaps for what they are
    assert [e.epoch for e in run.epochs] == evaluated
    assert any("not evaluated, by design" in n for n in run.notes), run.notes
    assert not any("never evaluated" in n for n in run.notes), run.notes


def test_report_tells_skipped_from_not_requested():
    from dist_tlc.tools.report import evaluation_gaps
    every2 = load_config(None, {"train.eval_every_epochs": 2, "train.evaluators": 3})
    notes = evaluation_gaps(every2, [2, 4, 8, 10])
    assert len(notes) == 2 and "by design" in notes[0] and "the 5 epochs in between" in notes[0]
    assert "1 requested epoch(s) never evaluated" in notes[1] and notes[1].endswith(": 6")
    assert evaluation_gaps(load_config(None), [1, 2, 3]) == []
    assert evaluation_gaps(load_config(None), [1, 4])[0].endswith(": 2-3")


# ------------------------------------------------------------------ two evaluator processes in a distributed run
@pytest.mark.sumo
@pytest.mark.slow
def test_two_evaluator_processes_share_the_epochs_of_a_distributed_run(tmp_path):
    run = tmp_path / "dist"
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(SMOKE), "--workers", "2",
         "--max-steps", "600", "--run-dir", str(run), "--set", "train.algo='a3c'", "--set", "a3c.rollout_steps=8",
         "--set", "train.eval_every_episodes=1", "--set", "train.evaluators=2", "--set", "train.log_every_seconds=5.0",
         "--set", "env.observation='vector'", "--set", "train.best_metric='mean_waiting_time'"],
        capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    events = read_events(run)
    evals = [e for e in events if e["event"] == "eval"]
    by_evaluator = Counter(e["evaluator"] for e in evals)
    assert set(by_evaluator) == {0, 1}, (by_evaluator, time.monotonic() - t0)  # both processes evaluated epochs
    epochs = [e["epoch"] for e in evals]
    assert len(epochs) == len(set(epochs)), epochs  # no epoch recorded twice...
    done = next(e for e in events if e["event"] == "done")
    assert done["dropped"].get("eval_not_in_flight", 0) == 0, done  # ...nor evaluated twice (a second answer)
    rows = read_csv(run / "eval.csv")
    assert {(int(r["epoch"]), int(r["evaluator"])) for r in rows} == {(e["epoch"], e["evaluator"]) for e in evals}
    assert Counter(int(r["epoch"]) for r in rows) == Counter({e: 1 for e in epochs})  # eval_episodes = 1 each
    skipped = [e["epoch"] for e in events if e["event"] == "eval_skipped"]
    assert {e["why"] for e in events if e["event"] == "eval_skipped"} <= {"evaluators_busy"}
    # every epoch of the run is evaluated once, skipped once, or was still being evaluated at the end
    unanswered = done["eval_unanswered"]
    last = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["eval_epoch"]
    assert sorted(epochs + skipped + unanswered) == list(range(1, last + 1)), (epochs, skipped, unanswered)
    assert len(unanswered) <= 2 + 1  # at most one per evaluator, and one waiting
    best = json.loads((run / "checkpoints" / "best.json").read_text())
    scores = {int(r["epoch"]): float(r["mean_waiting_time"]) for r in rows}
    assert best["epoch"] == min(scores, key=lambda e: (scores[e], e))  # whatever order the results came in
    names = {e["process"] for e in events if e["event"] in ("restart", "gave_up")}
    assert not names, names  # nobody died on the way
