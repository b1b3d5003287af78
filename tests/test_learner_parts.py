"""The learner's parts split out of learner.py, each alone: publishing.py (the wire format, when a
broadcast is due, which work may reach the core), checkpoints.py (the random streams, the
emergency checkpoint) and run_end.py (why a run ends, what it says)."""
from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
import torch

from dist_tlc.checkpoints import emergency_checkpoint, random_streams, set_random_streams
from dist_tlc.publishing import Publisher, on_the_wire, work_refusal
from dist_tlc.rundir import CheckpointError
from dist_tlc.run_end import RunEnd
from dist_tlc.transport import Message


def params(**arrays: np.ndarray) -> Message:
    return Message("params", "run", 0, 7, meta={"stop": False}, arrays=arrays)


def test_float16_on_the_wire_where_it_loses_nothing():
    msg = params(w=np.array([1.5, -2.0], np.float32), big=np.array([1e6], np.float32), n=np.array([3], np.int64))
    assert on_the_wire(msg, "float32") is msg
    wire = on_the_wire(msg, "float16")
    assert wire.arrays["w"].dtype == np.float16 and np.array_equal(wire.arrays["w"], msg.arrays["w"])
    assert wire.arrays["big"].dtype == np.float32, "beyond float16's range: sent as float32, not inf"
    assert wire.arrays["n"] is msg.arrays["n"]
    assert (wire.kind, wire.param_version, wire.meta) == ("params", 7, msg.meta)


def test_a_broadcast_goes_out_when_due_and_the_stop_to_every_evaluator(monkeypatch):
    sent: list[tuple[str, np.dtype]] = []
    pub = Publisher(lambda msg, channel: sent.append((channel, msg.arrays["w"].dtype)), 10, "float16")
    clock = [100.0]
    monkeypatch.setattr("dist_tlc.publishing.time.monotonic", lambda: clock[0])
    make = lambda: params(w=np.ones(2, np.float32))  # noqa: E731
    pub.publish(0, make, lambda: ["evaluator"])
    assert sent == [("actors", np.float16)] and pub.version == 0
    clock[0] += 0.5
    pub.publish(5, make, lambda: ["evaluator"])  # neither 10 updates on nor a second later
    assert len(sent) == 1
    pub.publish(10, make, lambda: ["evaluator"])
    clock[0] += 1.0
    pub.publish(10, make, lambda: ["evaluator"])  # the timer: late or restarted actors
    assert len(sent) == 3
    pub.publish(10, make, lambda: ["evaluator", "evaluator/1"], stop=True)
    assert sent[3:] == [("actors", np.float16), ("evaluator", np.float32), ("evaluator/1", np.float32)]


def test_work_refused_before_the_core_sees_it():
    work = lambda **meta: Message("gradients", "run", 1, 3, meta=meta)  # noqa: E731
    assert work_refusal(work(steps=9, learner="a"), 8, False, "a") == "steps_out_of_range"
    assert work_refusal(work(steps=8, learner="b"), 8, True, "a") == "other_learner"
    assert work_refusal(work(steps=8, learner="b"), 8, False, "a") is None  # off-policy data stays valid
    assert work_refusal(work(steps=8, learner="a"), 8, True, "a") is None


class Core:
    def __init__(self) -> None:
        self.states: dict[str, str] = {}

    def rng_states(self) -> dict[str, str]:
        return {"core": "seven"}

    def set_rng_states(self, states: dict[str, str]) -> None:
        self.states = states


def test_every_random_stream_comes_back_from_a_checkpoint():
    core = Core()
    state = random_streams(core)
    draws = random.random(), np.random.rand(), torch.rand(1).item()
    random.random(), np.random.rand(), torch.rand(1)  # the streams move on
    set_random_streams(state, core)
    assert (random.random(), np.random.rand(), torch.rand(1).item()) == draws
    assert core.states["core"] == "seven"
    set_random_streams({}, core)  # an older checkpoint holds none


def test_an_emergency_checkpoint_only_of_a_consistent_state(tmp_path):
    written: list[str] = []

    def write(why: str) -> Path:
        written.append(why)
        return tmp_path / "ckpt_000000001.pt"

    finite, nan = [torch.ones(2)], [torch.tensor([1.0, float("nan")])]
    assert emergency_checkpoint(RuntimeError("boom"), finite, write) == ("ckpt_000000001.pt", "")
    assert written == ["RuntimeError: boom"]
    assert emergency_checkpoint(CheckpointError("disk full"), finite, write) == (None, "the error was a checkpoint write")
    assert emergency_checkpoint(RuntimeError("x"), nan, write) == (None, "the parameters are not finite")

    def fails(why: str) -> Path:
        raise OSError("no space")
    saved, why_not = emergency_checkpoint(RuntimeError("x"), finite, fails)
    assert saved is None and why_not == "it could not be written (OSError: no space)"
    assert len(written) == 1


class BooksStub:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.events: list[tuple[str, dict]] = []

    def log(self, line: str, echo: bool = True) -> None:
        self.lines.append(line)

    def event(self, kind: str, **fields) -> None:
        self.events.append((kind, fields))


class ClockStub:
    elapsed = 12.345


@pytest.mark.parametrize("signal, failure, budget, why", [
    (None, None, True, "budget"), (None, None, False, "stopped"), ("SIGTERM", None, True, "signal"),
    ("SIGINT", "no actor ever worked", True, "failed"),
])
def test_why_a_run_ends(signal, failure, budget, why):
    end = RunEnd(BooksStub(), ClockStub())
    if signal:
        end.request_stop(signal)
        end.request_stop("SIGINT")  # the first signal is the one that asked
        assert end.stop_requested and end.stopped_by == signal and end.books.lines == [], "only flags"
    if failure:
        end.fail(failure)
    assert end.why(budget) == why


def test_what_the_end_of_a_run_says():
    end = RunEnd(BooksStub(), ClockStub())
    end.request_stop("SIGTERM")
    end.stopping()
    end.crashed("ValueError: x", None, "the parameters are not finite")
    end.crashed("ValueError: y", "ckpt_000000002.pt", "")  # the first error is the run's failure
    end.done("signal", 10, 2, 5, {"duplicate": 1}, 0, [])
    assert end.books.lines == [
        "terminated: writing a final checkpoint (SIGTERM)",
        "FAILED: ValueError: x; no emergency checkpoint: the parameters are not finite",
        "FAILED: ValueError: y; emergency checkpoint ckpt_000000002.pt",
        "done: 10 steps, 2 episodes, 5 updates in 12.3 s; dropped {'duplicate': 1}; messages missing in sequence 0"]
    kinds = [k for k, _ in end.books.events]
    assert kinds == ["failed", "failed", "done"]
    assert end.books.events[1][1]["why"] == "the learner stopped on an error: ValueError: x"
    assert end.books.events[2][1] == {"why": "signal", "signal": "SIGTERM", "steps": 10, "episodes": 2, "updates": 5,
                                      "seconds": 12.35, "dropped": {"duplicate": 1}, "seq_gaps": 0,
                                      "eval_unanswered": [], "time_s": 12.35}
