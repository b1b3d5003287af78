"""Wire format: a JSON header frame, then one raw buffer frame per array. Never pickle.

A pickle from the network runs code, so every message is plain JSON plus typed byte buffers
whose dtype, shape and length are checked before numpy ever looks at them.
"""
from __future__ import annotations

import collections
import json
import logging
import math
from dataclasses import dataclass, field
from typing import Any, Collection, Protocol, Sequence

import numpy as np

PROTOCOL_VERSION = 3  # 2: parameter broadcasts travel under a channel topic (CHANNEL_TOPICS)
# 3: one channel per evaluator ("dtlc.e0.", "dtlc.e1.", ...; was one "dtlc.e" for all), so a
# version-2 evaluator would subscribe by prefix to every evaluator's requests; it is refused instead
# Parameter broadcasts go to channels. Actors need every version; an evaluator needs the one
# snapshot per epoch the learner hands it. A ZeroMQ PUB filters by topic on the sending side, so an
# evaluator does not receive (and copy, and queue) the ~20 broadcasts a second meant for actors,
# nor the requests meant for the other evaluators. "evaluator" is evaluator 0's channel, and
# "evaluator/K" evaluator K's (K >= 1; train.evaluators). SUB topics match by prefix, so every
# topic ends in a delimiter: b"dtlc.e1." is no prefix of b"dtlc.e10.", nor b"dtlc.p" of any of them.
CHANNEL_TOPICS = {"actors": b"dtlc.p", "evaluator": b"dtlc.e0."}
_EVALUATOR_TOPIC = b"dtlc.e%d."


def evaluator_channel(index: int) -> str:
    """The broadcast channel of evaluator `index` (0, 1, ...): its own, so no two get one request."""
    if index < 0:
        raise ValueError(f"evaluator index {index} < 0")
    return "evaluator" if index == 0 else f"evaluator/{index}"


def channel_topic(channel: str) -> bytes:
    """The ZeroMQ topic of a broadcast channel; a clear error for an unknown one."""
    if channel in CHANNEL_TOPICS:
        return CHANNEL_TOPICS[channel]
    name, sep, index = channel.partition("/")
    # one spelling per topic ("evaluator", not "evaluator/0"; no leading zeros): the in-process
    # transport matches channels by name, zmq by topic, and the two must agree
    if name == "evaluator" and sep and index.isdigit() and index.isascii() and index[0] != "0":
        return _EVALUATOR_TOPIC % int(index)
    raise ValueError(f"unknown channel {channel!r}; expected one of {sorted(CHANNEL_TOPICS)} "
                     f"or 'evaluator/K' for evaluator K >= 1")
KINDS = frozenset({"gradients", "transitions", "params", "heartbeat", "episode", "eval"})
DTYPES = frozenset({"uint8", "int8", "int32", "int64", "float16", "float32", "float64", "bool"})
MAX_ARRAY_BYTES = 2**31  # one array may declare at most 2 GiB; stops a header from forcing huge allocations
MAX_HEADER_BYTES = 1 << 20  # a header is shapes and a few stats; 1 MiB is generous
MAX_NDIM = 32  # numpy's own limit
# Kinds whose float arrays must be finite before the learner uses them (NaN poisons weights / sum tree).
FINITE_KINDS = frozenset({"gradients", "transitions"})
_FIELDS = {"protocol": int, "run_id": str, "kind": str, "actor_id": int, "param_version": int,
           "meta": dict, "arrays": list}


class MessageError(ValueError):
    """A message that must be dropped. `reason` is a short stable code used as a counter key."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail


@dataclass(eq=False)  # eq=False: comparing dicts of arrays with == is ambiguous in numpy
class Message:
    kind: str
    run_id: str
    actor_id: int
    param_version: int
    meta: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


def _wire_dtype(dtype: np.dtype) -> np.dtype:
    # Little-endian on the wire so hosts agree; a no-op on x86/ARM.
    return dtype.newbyteorder("<") if dtype.itemsize > 1 else dtype


def encode(msg: Message) -> list[bytes | memoryview]:
    """Frames for `msg`: header bytes, then one memoryview per array (no copy if contiguous)."""
    if msg.kind not in KINDS:
        raise MessageError("kind", f"cannot send unknown kind {msg.kind!r}; known: {sorted(KINDS)}")
    specs, buffers = [], []
    for name, value in msg.arrays.items():
        arr = np.asarray(value)
        if arr.dtype.name not in DTYPES:
            raise MessageError("dtype", f"array {name!r} has dtype {arr.dtype}; allowed: {sorted(DTYPES)}")
        if arr.nbytes > MAX_ARRAY_BYTES:
            raise MessageError("size", f"array {name!r} is {arr.nbytes} bytes > {MAX_ARRAY_BYTES}")
        arr = np.asarray(arr, dtype=_wire_dtype(arr.dtype), order="C")  # ascontiguousarray would make 0-d 1-d
        specs.append({"name": str(name), "dtype": arr.dtype.name, "shape": list(arr.shape)})
        buffers.append(memoryview(arr.reshape(-1).view(np.uint8)))  # byte view: same memory, any dtype
    header = {"protocol": PROTOCOL_VERSION, "run_id": msg.run_id, "kind": msg.kind,
              "actor_id": int(msg.actor_id), "param_version": int(msg.param_version),
              "meta": msg.meta, "arrays": specs}
    try:
        head = json.dumps(header, separators=(",", ":")).encode("utf-8")
    except (TypeError, ValueError) as e:
        raise MessageError("bad_header", f"meta is not JSON-serialisable: {e}") from e
    return [head, *buffers]


def _view(frame: Any) -> memoryview:
    """Flat byte view of bytes / memoryview / zmq.Frame (duck-typed so this module needs no zmq)."""
    buf = getattr(frame, "buffer", frame)  # zmq.Frame exposes its memory as .buffer
    view = memoryview(buf)
    return view if view.format == "B" and view.ndim == 1 else view.cast("B")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)  # JSON true must not pass as 1


def _parse_header(raw: memoryview) -> dict[str, Any]:
    if raw.nbytes > MAX_HEADER_BYTES:
        raise MessageError("bad_header", f"header is {raw.nbytes} bytes > {MAX_HEADER_BYTES}")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise MessageError("bad_header", f"header is not UTF-8 JSON ({type(e).__name__})") from e
    if not isinstance(header, dict):
        raise MessageError("bad_header", f"header is a JSON {type(header).__name__}, not an object")
    if "protocol" in header and header["protocol"] != PROTOCOL_VERSION:  # checked first: fields may change
        raise MessageError("protocol", f"protocol {header['protocol']!r} != {PROTOCOL_VERSION}")
    for key, typ in _FIELDS.items():
        if key not in header:
            raise MessageError("bad_header", f"header lacks field {key!r}")
        ok = _is_int(header[key]) if typ is int else isinstance(header[key], typ)
        if not ok:
            raise MessageError("bad_header", f"field {key!r} should be {typ.__name__}")
    return header


def _parse_spec(spec: Any) -> tuple[str, np.dtype, tuple[int, ...], int]:
    if not isinstance(spec, dict) or not isinstance(spec.get("name"), str):
        raise MessageError("bad_header", f"array spec {spec!r} lacks a string name")
    name, dtype_name, shape = spec["name"], spec.get("dtype"), spec.get("shape")
    if dtype_name not in DTYPES:
        raise MessageError("dtype", f"array {name!r} has dtype {dtype_name!r}; allowed: {sorted(DTYPES)}")
    if (not isinstance(shape, list) or len(shape) > MAX_NDIM
            or not all(_is_int(d) and d >= 0 for d in shape)):
        raise MessageError("shape", f"array {name!r} has shape {shape!r}; want a list of ints >= 0")
    dtype = _wire_dtype(np.dtype(dtype_name))
    nbytes = math.prod(shape) * dtype.itemsize  # Python ints: no overflow on absurd shapes
    if nbytes > MAX_ARRAY_BYTES:
        raise MessageError("size", f"array {name!r} declares {nbytes} bytes > {MAX_ARRAY_BYTES}")
    return name, dtype, tuple(shape), nbytes


def decode(frames: Sequence[Any], run_id: str | None = None) -> Message:
    """Message from frames; arrays are zero-copy (read-only) views of the frame buffers."""
    if not frames:
        raise MessageError("bad_header", "no frames")
    header = _parse_header(_view(frames[0]))
    if run_id is not None and header["run_id"] != run_id:
        raise MessageError("run_id", f"run_id {header['run_id']!r} != {run_id!r}")
    if header["kind"] not in KINDS:
        raise MessageError("kind", f"unknown kind {header['kind']!r}")
    specs = header["arrays"]
    if len(frames) - 1 != len(specs):
        raise MessageError("frame_count", f"{len(frames) - 1} buffer frames for {len(specs)} arrays")
    arrays: dict[str, np.ndarray] = {}
    for spec, frame in zip(specs, frames[1:]):
        name, dtype, shape, nbytes = _parse_spec(spec)
        if name in arrays:
            raise MessageError("bad_header", f"array name {name!r} appears twice")
        buf = _view(frame)
        if buf.nbytes != nbytes:
            raise MessageError("size", f"array {name!r}: {buf.nbytes} bytes, shape {list(shape)} "
                                       f"x {dtype.name} needs {nbytes}")
        arrays[name] = np.frombuffer(buf, dtype=dtype).reshape(shape)
    return Message(kind=header["kind"], run_id=header["run_id"], actor_id=header["actor_id"],
                   param_version=header["param_version"], meta=header["meta"], arrays=arrays)


def check_finite(msg: Message) -> None:
    """Raise MessageError("non_finite") if any float array holds NaN or Inf."""
    for name, arr in msg.arrays.items():
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise MessageError("non_finite", f"{msg.kind} array {name!r} from actor {msg.actor_id}")


def decode_or_drop(frames: Sequence[Any], run_id: str | None, dropped: collections.Counter,
                   log: logging.Logger, source: str,
                   finite_kinds: Collection[str] = FINITE_KINDS) -> Message | None:
    """decode() + check_finite(); a bad message is counted by reason, logged, and None returned."""
    try:
        msg = decode(frames, run_id=run_id)
        if msg.kind in finite_kinds:
            check_finite(msg)
        return msg
    except MessageError as e:
        dropped[e.reason] += 1
        n = dropped[e.reason]
        if n <= 10 or n % 1000 == 0:  # rate-limited: a flood of junk must not flood the log
            log.warning("%s: dropped bad message #%d (%s)", source, n, e)
        return None


class LearnerTransport(Protocol):
    """What the learner needs; LearnerEndpoint (zmq) and InProcHub.learner_side() provide it."""
    dropped: collections.Counter

    def recv(self, timeout_ms: int | None = 0) -> Message | None: ...
    def publish(self, msg: Message, channel: str = "actors") -> None: ...
    def close(self) -> None: ...


class ActorTransport(Protocol):
    """What an actor needs; ActorEndpoint (zmq) and InProcHub.actor_side() provide it."""
    dropped: collections.Counter
    run_id: str | None  # None accepts any run; an actor may adopt the run id of the first params

    def send(self, msg: Message) -> None: ...
    def poll_params(self, timeout_ms: int = 0) -> Message | None: ...
    def close(self) -> None: ...
