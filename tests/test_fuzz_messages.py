"""Malformed messages of every kind against the real learner on a real ZeroMQ endpoint.

Every malformation in MALFORMED is sent from a raw PUSH socket, each followed by a valid message
of the run (a gradient or a transitions batch, a heartbeat, an episode, an evaluation answer) from
the "actor" the supervisor would have started. The learner must take every valid one (updates
applied, steps and episodes counted), count every bad one under its reason (transport drops
included: metrics.csv and the done event), never raise, and not let a forged count move the step
budget or a forged heartbeat keep an actor alive. docs/reliability.md, "Malformed messages", has
the table; `pytest -q tests/test_fuzz_messages.py` reproduces it. No SUMO: the valid messages are
built here.
"""
from __future__ import annotations

import copy
import csv
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
import zmq
from zmq.utils.monitor import recv_monitor_message

from dist_tlc.config import load_config
from dist_tlc.events import EVALUATOR_ID, read_events
from dist_tlc.rundir import RunDir
from dist_tlc.tools.bench.util import SyntheticApexActor
from dist_tlc.transport import LearnerEndpoint, Message, encode
from dist_tlc.transport.messages import PROTOCOL_VERSION
from dist_tlc.wiring import make_learner, message_limits

SMOKE = Path(__file__).resolve().parent.parent / "configs" / "smoke.toml"
RUN = "fuzz-run"
ACTOR, ACTOR_INC = 0, 4242  # the actor "the supervisor started" (process_started), and its incarnation
EVAL_INC = 777
STEPS = 8  # decisions of each valid work message (a3c.rollout_steps, apex.send_every)
MAX_STEPS = 10**6  # the run's step budget: a forged count must not reach it
FRAME_SHAPE = (6,)  # the smoke junction's vector observation (small messages: the test stays fast)


class Sender:
    """A raw PUSH to the learner and the run's valid messages, each with the actor's next seq."""

    def __init__(self, learner: Any, endpoint: LearnerEndpoint, algo: str):
        self.learner, self.endpoint, self.algo = learner, endpoint, algo
        self.ctx = zmq.Context()
        self.sock = self.ctx.socket(zmq.PUSH)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.connect(endpoint.data_address)
        self.seqs: dict[tuple[int, int], int] = {}
        self.sent = 0
        self.valid: dict[str, int] = {}
        self.synthetic = SyntheticApexActor(ACTOR, frame_shape=FRAME_SHAPE, stack=1, batch=STEPS)

    def close(self) -> None:
        self.sock.close(linger=0)
        self.ctx.term()

    def seq(self, actor_id: int = ACTOR, incarnation: int = ACTOR_INC) -> int:
        key = (actor_id, incarnation)
        self.seqs[key] = self.seqs.get(key, 0) + 1
        return self.seqs[key]

    def meta(self, kind: str, actor_id: int = ACTOR, incarnation: int = ACTOR_INC) -> dict[str, Any]:
        base = {"seq": self.seq(actor_id, incarnation), "incarnation": incarnation}
        if kind in ("gradients", "transitions"):
            return {**base, "steps": STEPS, "learner": self.learner.incarnation, "loss": 0.5}
        if kind == "heartbeat":
            return {**base, "learner": self.learner.incarnation, "steps_total": 1, "episode": 0}
        if kind == "episode":
            return {**base, "learner": self.learner.incarnation, "episode_index": self.learner.episodes, "seed": 3,
                    "mean_queue": 1.5, "mean_waiting_time": 4.25, "mean_reward": -0.5, "mean_delay": 9.0,
                    "vehicles_finished": 40, "sim_error": "", "signals": [{"tls_id": "J0", "green_share": [0.5, 0.5]}]}
        if kind == "eval":
            row = {"controller": "a3c-camera", "seed": 100, "mean_queue": 1.0, "mean_waiting_time": 3.0,
                   "mean_reward": -0.25, "mean_delay": 7.5, "epoch": 1, "params_elapsed_s": 1.0}
            return {**base, "epoch": self.eval_epoch(), "rows": [row], "seconds": 2.0}
        raise ValueError(kind)

    def eval_epoch(self) -> int:
        """The epoch the evaluator holds (or the newest waiting one); 0 (not in flight) when none."""
        held = self.learner.evals.assigned.get(EVALUATOR_ID)
        return held.epoch if held is not None else max(self.learner.evals.requests, default=0)

    def arrays(self) -> dict[str, np.ndarray]:
        if self.algo == "a3c":
            return {k: np.zeros(tuple(p.shape), np.float32) for k, p in self.learner.core.model.named_parameters()}
        batch = self.synthetic.next_batch()
        batch["frames"] = batch["frames"].astype(np.float32)  # the vector observation's frames
        # the signal of each frame and transition, as ApexActorCore sends them (one signal here)
        batch["frame_agents"] = np.zeros(len(batch["frame_serials"]), np.int64)
        batch["agents"] = np.zeros(len(batch["actions"]), np.int64)
        return batch

    def message(self, kind: str | None = None, **meta: Any) -> Message:
        """A valid message of `kind` (default: the algorithm's work) from the actor, meta overridden."""
        kind = kind or self.learner.algo.message_kind
        actor_id = EVALUATOR_ID if kind == "eval" else ACTOR
        incarnation = EVAL_INC if kind == "eval" else ACTOR_INC
        arrays = self.arrays() if kind == self.learner.algo.message_kind else {}
        return Message(kind, RUN, actor_id, self.learner.core.updates, {**self.meta(kind, actor_id, incarnation), **meta},
                       arrays)

    def frames(self, kind: str | None = None, **meta: Any) -> list[bytes]:
        return [bytes(f) for f in encode(self.message(kind, **meta))]

    def send(self, frames: list[bytes]) -> None:
        self.sock.send_multipart(frames)
        self.sent += 1

    def send_valid(self, kind: str) -> None:
        if kind == "eval":  # an answer the learner waits for, or one it must drop (eval_not_in_flight)
            kind = "eval" if self.eval_epoch() else "eval_not_in_flight"
            self.send(self.frames("eval"))
        else:
            self.send(self.frames(kind))
        self.valid[kind] = self.valid.get(kind, 0) + 1

    def settle(self) -> None:
        """Step the learner until everything sent has been received or dropped (deadline: a guard)."""
        deadline = time.monotonic() + 20
        while self.endpoint.received + sum(self.endpoint.dropped.values()) < self.sent:
            assert time.monotonic() < deadline, f"{self.sent} sent, {self.endpoint.received} received, " \
                                                f"{dict(self.endpoint.dropped)} dropped by the transport"
            self.learner.step(timeout_ms=20)
        self.learner.step(timeout_ms=0)


# ----------------------------------------------------------------- the malformations
def header_of(frames: list[bytes]) -> dict:
    return json.loads(frames[0])


def rewrite(frames: list[bytes], change: Callable[[dict], None]) -> list[bytes]:
    """frames with the header changed by change(header) (json.dumps writes NaN and Infinity as such)."""
    header = header_of(frames)
    change(header)
    return [json.dumps(header).encode(), *frames[1:]]


def set_meta(**fields: Any) -> Callable[[dict], None]:
    def change(h: dict) -> None:
        for k, v in fields.items():
            if v is ...:
                h["meta"].pop(k, None)
            else:
                h["meta"][k] = v
    return change


def set_spec(index: int = 0, **fields: Any) -> Callable[[dict], None]:
    return lambda h: h["arrays"][index].update(fields)


def work(s: Sender, change: Callable[[dict], None]) -> list[bytes]:
    return rewrite(s.frames(), change)


def of(kind: str, change: Callable[[dict], None]) -> Callable[[Sender], list[bytes]]:
    return lambda s: rewrite(s.frames(kind), change)


def nan_array(s: Sender) -> list[bytes]:
    msg = s.message()
    name = "returns" if s.algo == "apex" else next(iter(msg.arrays))
    arrays = {k: np.array(v, copy=True) for k, v in msg.arrays.items()}
    arrays[name].flat[0] = np.nan if s.algo == "a3c" else np.inf
    return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta, arrays))]


def wrong_dtype(s: Sender) -> list[bytes]:
    msg = s.message()
    name = "returns" if s.algo == "apex" else next(iter(msg.arrays))
    arrays = dict(msg.arrays)
    arrays[name] = arrays[name].astype(np.float64)  # the right values, the wrong width
    return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta, arrays))]


def wrong_shape(s: Sender) -> list[bytes]:
    msg = s.message()
    name = "frames" if s.algo == "apex" else next(iter(msg.arrays))
    arrays = dict(msg.arrays)
    arrays[name] = arrays[name].reshape(-1)[: arrays[name].size // 2 * 2].reshape(2, -1)
    return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta, arrays))]


def missing_array(s: Sender) -> list[bytes]:
    msg = s.message()
    arrays = dict(msg.arrays)
    arrays.pop("priorities" if s.algo == "apex" else next(iter(arrays)))
    return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta, arrays))]


def with_values(algo: str, **changes: Callable[[np.ndarray], np.ndarray]) -> Callable[[Sender], list[bytes] | None]:
    """A valid work message of `algo` with some arrays' values changed (dtype and shape kept)."""
    def make(s: Sender) -> list[bytes] | None:
        if s.algo != algo:
            return None
        msg = s.message()
        arrays = dict(msg.arrays)
        for name, change in changes.items():
            name = next(iter(arrays)) if name == "first" else name
            arrays[name] = change(np.array(arrays[name], copy=True)).astype(arrays[name].dtype)
        return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta, arrays))]
    return make


def extra_array(s: Sender) -> list[bytes]:
    msg = s.message()
    return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta,
                                             {**msg.arrays, "payload": np.zeros(16, np.uint8)}))]


def over_the_kind_cap(s: Sender) -> list[bytes] | None:
    """More array bytes than a transitions batch may carry, each frame within ZeroMQ's per-frame
    cap. (A gradient's layout is the model's exact shapes: it cannot be bigger and still fit.)"""
    if s.algo != "apex":
        return None
    msg, cap = s.message(), s.endpoint.limits["transitions"].array_bytes
    arrays = dict(msg.arrays)
    arrays["frames"] = np.zeros((cap // 2 // (4 * FRAME_SHAPE[0]) + 1, *FRAME_SHAPE), np.float32)
    arrays["obs_refs"] = np.zeros((cap // 2 // 8 + 1, 1), np.int64)
    return [bytes(f) for f in encode(Message(msg.kind, RUN, ACTOR, msg.param_version, msg.meta, arrays))]


def arrays_in_a_heartbeat(s: Sender) -> list[bytes]:
    return [bytes(f) for f in encode(Message("heartbeat", RUN, ACTOR, 0, s.meta("heartbeat"),
                                             {"x": np.zeros(1024, np.float32)}))]


def over_the_header_cap(kind: str, field: str) -> Callable[[Sender], list[bytes]]:
    """A header of `kind` just over its cap (under ZeroMQ's frame cap: it reaches decode)."""
    def make(s: Sender) -> list[bytes]:
        n = s.endpoint.limits[kind].header_bytes
        assert n + 2048 < s.endpoint.max_frame_bytes
        return rewrite(s.frames(kind), set_meta(**{field: "x" * n}))
    return make


def duplicate(s: Sender) -> list[bytes]:
    return rewrite(s.frames("heartbeat"), set_meta(seq=s.learner._last_seq[ACTOR][1]))  # the last one it took


# (name, expected drop reason, frames(sender)); "work" is the algorithm's own kind
MALFORMED: list[tuple[str, str, Callable[[Sender], list[bytes] | None]]] = [
    ("not JSON", "bad_header", lambda s: [b"\xff\xfe not json"]),
    ("JSON list header", "bad_header", lambda s: [b"[1, 2, 3]"]),
    ("header lacks run_id", "bad_header", lambda s: work(s, lambda h: h.pop("run_id"))),
    ("actor_id true", "bad_header", lambda s: work(s, lambda h: h.update(actor_id=True))),
    ("actor_id 2**40", "bad_header", lambda s: work(s, lambda h: h.update(actor_id=2**40))),
    ("param_version '7'", "bad_header", lambda s: work(s, lambda h: h.update(param_version="7"))),
    ("other protocol", "protocol", lambda s: work(s, lambda h: h.update(protocol=PROTOCOL_VERSION + 1))),
    ("foreign run id", "run_id", lambda s: work(s, lambda h: h.update(run_id="someone-else"))),
    ("unknown kind", "kind", lambda s: work(s, lambda h: h.update(kind="pickle"))),
    ("work seq 'x'", "bad_meta", lambda s: work(s, set_meta(seq="x"))),
    ("work seq NaN", "non_finite", lambda s: work(s, set_meta(seq=float("nan")))),
    ("work seq Infinity", "non_finite", lambda s: work(s, set_meta(seq=float("inf")))),
    ("work seq 1e400", "non_finite", lambda s: with_raw_seq(s.frames(), "1e400")),
    ("work seq [1]", "bad_meta", lambda s: work(s, set_meta(seq=[1]))),
    ("work seq 1.5", "bad_meta", lambda s: work(s, set_meta(seq=1.5))),
    ("work seq true", "bad_meta", lambda s: work(s, set_meta(seq=True))),
    ("work seq 0", "bad_meta", lambda s: work(s, set_meta(seq=0))),
    ("work seq missing", "bad_meta", lambda s: work(s, set_meta(seq=...))),
    ("work incarnation null", "bad_meta", lambda s: work(s, set_meta(incarnation=None))),
    ("work incarnation -1", "bad_meta", lambda s: work(s, set_meta(incarnation=-1))),
    ("work incarnation 2**64", "bad_meta", lambda s: work(s, set_meta(incarnation=2**64))),
    ("work steps 'x'", "bad_meta", lambda s: work(s, set_meta(steps="x"))),
    ("work steps -5", "bad_meta", lambda s: work(s, set_meta(steps=-5))),
    ("work steps 10**20", "bad_meta", lambda s: work(s, set_meta(steps=10**20))),
    ("work steps missing", "bad_meta", lambda s: work(s, set_meta(steps=...))),
    ("work steps 10**12 (forged budget)", "steps_out_of_range", lambda s: s.frames(steps=10**12)),
    ("work learner token 5", "bad_meta", lambda s: work(s, set_meta(learner=5))),
    ("work loss 'low'", "bad_meta", lambda s: work(s, set_meta(loss="low"))),
    ("work loss 1e300", "bad_meta", lambda s: work(s, set_meta(loss=1e300))),
    ("work from evaluator id", "actor_id", lambda s: work(s, lambda h: h.update(actor_id=-2))),
    # Ape-X transitions are off-policy: another learner's are data like any other (not malformed)
    ("work of another learner", "other_learner", lambda s: s.frames(learner="a-dead-learner") if s.algo == "a3c" else None),
    ("heartbeat seq 'x'", "bad_meta", of("heartbeat", set_meta(seq="x"))),
    ("heartbeat incarnation '1'", "bad_meta", of("heartbeat", set_meta(incarnation="1"))),
    ("heartbeat unexpected field", "bad_meta", of("heartbeat", set_meta(command="rm -rf"))),
    ("heartbeat steps_total -1", "bad_meta", of("heartbeat", set_meta(steps_total=-1))),
    ("heartbeat forged (not the actor's process)", "unknown_process",
     lambda s: rewrite(s.frames("heartbeat"), set_meta(incarnation=ACTOR_INC + 1, seq=10**6))),
    ("heartbeat repeated seq", "duplicate", duplicate),
    ("heartbeat header over its cap", "size", over_the_header_cap("heartbeat", "learner")),
    ("heartbeat with arrays", "arrays", arrays_in_a_heartbeat),
    ("episode episode_index 'x'", "bad_meta", of("episode", set_meta(episode_index="x"))),
    ("episode episode_index 10**30", "bad_meta", of("episode", set_meta(episode_index=10**30))),
    ("episode episode_index missing", "bad_meta", of("episode", set_meta(episode_index=...))),
    ("episode mean_queue 'abc'", "bad_meta", of("episode", set_meta(mean_queue="abc"))),
    ("episode mean_waiting_time null", "bad_meta", of("episode", set_meta(mean_waiting_time=None))),
    ("episode seed 1.5", "bad_meta", of("episode", set_meta(seed=1.5))),
    ("episode nested 6 deep", "bad_meta", of("episode", set_meta(signals=[[[[[[1]]]]]]))),
    ("episode list of 5000", "bad_meta", of("episode", set_meta(signals=[0] * 5000))),
    ("episode header over its cap", "size", over_the_header_cap("episode", "sim_error")),
    ("episode from evaluator id", "actor_id", of("episode", lambda h: h.update(actor_id=-1))),
    ("eval epoch 'x'", "bad_meta", of("eval", set_meta(epoch="x"))),
    ("eval rows 'x'", "bad_meta", of("eval", set_meta(rows="x"))),
    ("eval rows []", "bad_meta", of("eval", set_meta(rows=[]))),
    ("eval row lacks mean_waiting_time", "bad_meta",
     of("eval", lambda h: h["meta"]["rows"][0].pop("mean_waiting_time"))),
    ("eval row mean_reward [1]", "bad_meta", of("eval", lambda h: h["meta"]["rows"][0].update(mean_reward=[1]))),
    ("eval seconds -1", "bad_meta", of("eval", set_meta(seconds=-1))),
    ("eval from actor id", "actor_id", of("eval", lambda h: h.update(actor_id=3))),
    ("params sent to the learner", "unexpected_kind",
     lambda s: [bytes(f) for f in encode(Message("params", RUN, 9, 0, {"stop": True}))]),
    ("truncated multipart", "frame_count", lambda s: s.frames()[:-1]),
    ("extra frame", "frame_count", lambda s: [*s.frames(), b"\x00" * 8]),
    ("frame shorter than its spec", "size", lambda s: [*s.frames()[:-1], b"\x00" * 3]),
    ("array dtype 'object'", "dtype", lambda s: work(s, set_spec(dtype="object"))),
    ("array shape [-1]", "shape", lambda s: work(s, set_spec(shape=[-1]))),
    ("array shape [2**40, 2**40]", "size", lambda s: work(s, set_spec(shape=[2**40, 2**40]))),
    ("array float64, not float32", "dtype", wrong_dtype),
    ("array shape not the layout's", "shape", wrong_shape),
    ("array missing", "arrays", missing_array),
    ("array not in the layout", "arrays", extra_array),
    ("arrays over the kind's cap", "size", over_the_kind_cap),
    ("NaN / Inf in an array", "non_finite", nan_array),
    # well-formed arrays whose values no actor sends: the core's checks
    ("gradient of norm 1e20 (finite; Adam's moment would overflow)", "grad_norm",
     with_values("a3c", first=lambda g: np.full_like(g, 1e20))),
    ("gradient just over a3c.max_grad_norm", "grad_norm", with_values("a3c", first=lambda g: np.full(g.shape, 50.0))),
    ("transition action the signal lacks", "out_of_range", with_values("apex", actions=lambda x: x + 2)),
    ("transition action -1", "out_of_range", with_values("apex", actions=lambda x: x * 0 - 1)),
    ("transition of a signal the run lacks", "out_of_range", with_values("apex", agents=lambda x: x + 1)),
    ("frame of a signal the run lacks", "out_of_range", with_values("apex", frame_agents=lambda x: x + 1)),
    ("transition discount 2", "out_of_range", with_values("apex", discounts=lambda x: x * 0 + 2)),
    ("transition return 1e30", "out_of_range", with_values("apex", returns=lambda x: x * 0 + 1e30)),
    ("transition priority 1e30", "out_of_range", with_values("apex", priorities=lambda x: x * 0 + 1e30)),
    ("transition with more actions than agents", "shape", with_values("apex", actions=lambda x: np.append(x, 0))),
]


def with_raw_seq(frames: list[bytes], seq_text: str) -> list[bytes]:
    """frames with the header's seq written as `seq_text` (a JSON number json.dumps never writes)."""
    head = header_of(frames)
    head["meta"]["seq"] = "@SEQ@"
    return [json.dumps(head).replace('"@SEQ@"', seq_text).encode(), *frames[1:]]


# ----------------------------------------------------------------- the run
def run_overrides(algo: str) -> dict[str, Any]:
    """The run: the smoke junction's vector observation (small messages), epochs of one episode
    (so evaluation answers are awaited), a step budget no valid message comes near."""
    return {"train.algo": algo, "env.observation": "vector", "a3c.rollout_steps": STEPS, "apex.send_every": STEPS,
            "apex.min_replay": 2 * STEPS, "apex.batch_size": 4, "apex.capacity": 1000,
            "apex.max_replay_ratio": 1.0,  # an update per 4 transitions received, not one per step
            "train.eval_every_episodes": 1, "train.max_steps": MAX_STEPS, "train.log_every_seconds": 600.0,
            "train.tensorboard": False, "train.checkpoint_every": 10**6}


@pytest.fixture(params=["a3c", "apex"])
def run(request, tmp_path):
    algo = request.param
    cfg = load_config(SMOKE, run_overrides(algo))
    endpoint = LearnerEndpoint(RUN, limits=message_limits(cfg))
    learner = make_learner(cfg, endpoint, RunDir(tmp_path / "run"), RUN, echo=False)
    learner.process_started(ACTOR, ACTOR_INC)  # as the supervisor does for the processes it starts
    learner.process_started(EVALUATOR_ID, EVAL_INC)
    sender = Sender(learner, endpoint, algo)
    try:
        yield learner, endpoint, sender
    finally:
        sender.close()
        endpoint.close()


def test_every_malformed_message_is_counted_and_the_learner_keeps_training(run):
    learner, endpoint, s = run
    assert len({name for name, *_ in MALFORMED}) == len(MALFORMED) >= 20
    work_kind = learner.algo.message_kind
    kinds = [work_kind, "heartbeat", "episode", "eval"]
    for _ in range(3):  # something to duplicate, an epoch to evaluate, a replay to sample
        s.send_valid(work_kind)
        s.send_valid("episode")
    s.settle()
    tried = 0
    for i, (name, reason, make) in enumerate(MALFORMED):
        frames = make(s)
        if frames is None:  # not a malformation for this algorithm
            continue
        before, seen = Counter(learner.dropped), learner.last_seen.get(ACTOR)
        s.send(frames)
        s.settle()
        assert Counter(learner.dropped) - before == Counter({reason: 1}), name  # counted, under its reason
        assert learner.last_seen.get(ACTOR) == seen, name  # and no dropped message keeps the actor alive
        tried += 1
        s.send_valid(kinds[i % len(kinds)])
        s.settle()
    # every valid message was taken, and nothing else: updates, steps (the budget), episodes, evaluations
    assert learner.contributions[ACTOR] == s.valid[work_kind]
    assert learner.steps == STEPS * s.valid[work_kind] and not learner.budget_reached()
    assert learner.episodes == s.valid["episode"]
    assert len(learner.eval_history) == s.valid["eval"] > 0
    if work_kind == "gradients":
        assert learner.core.updates == s.valid[work_kind]
    else:
        assert learner.core.updates > 0  # sampled and trained on what the valid batches put in the replay
    assert learner.last_seen[ACTOR] > 0
    # the transport's drops are in the learner's books: metrics.csv and the done event
    bad = sum(learner.dropped.values()) - learner.dropped["eval_not_in_flight"]
    assert bad == tried and learner.dropped["eval_not_in_flight"] == s.valid.get("eval_not_in_flight", 0)
    learner.finish()
    with open(learner.rundir.path / "metrics.csv") as f:
        last = list(csv.DictReader(f))[-1]
    assert int(last["train/dropped"]) == sum(learner.dropped.values())
    done = read_events(learner.rundir.path, ["done"])[-1]
    assert done["dropped"] == dict(learner.dropped)
    assert endpoint.dropped and all(done["dropped"][r] >= n for r, n in endpoint.dropped.items())


def test_a_frame_over_maxmsgsize_is_refused_before_it_is_read(run):
    """A frame larger than any the run's kinds may carry: libzmq closes the sender's connection as
    the frame's size arrives, so the learner never allocates or decodes it; the actor's messages
    on their own connection go on being applied."""
    learner, endpoint, s = run
    assert endpoint.max_frame_bytes < 64 << 20  # far below the 2 GiB the format allows
    ctx = zmq.Context()
    attacker = ctx.socket(zmq.PUSH)
    attacker.setsockopt(zmq.LINGER, 0)
    monitor = attacker.get_monitor_socket(zmq.EVENT_DISCONNECTED)
    try:
        attacker.connect(endpoint.data_address)
        head = copy.deepcopy(header_of(s.frames("heartbeat")))
        head["arrays"] = [{"name": "x", "dtype": "uint8", "shape": [endpoint.max_frame_bytes + 1]}]
        attacker.send_multipart([json.dumps(head).encode(), np.zeros(endpoint.max_frame_bytes + 1, np.uint8)])
        disconnected, deadline = False, time.monotonic() + 20
        while not disconnected:
            assert time.monotonic() < deadline, "the learner kept reading a frame over its MAXMSGSIZE"
            learner.step(timeout_ms=20)
            if monitor.poll(10):
                disconnected = recv_monitor_message(monitor)["event"] == zmq.EVENT_DISCONNECTED
        for _ in range(3):
            s.send_valid(learner.algo.message_kind)
        s.settle()
        assert learner.contributions[ACTOR] == 3 and endpoint.received == 3
        assert sum(endpoint.dropped.values()) == 0  # never decoded: refused by libzmq, not by us
    finally:
        attacker.disable_monitor()
        monitor.close(linger=0)
        attacker.close(linger=0)
        ctx.term()
