"""Wire format: a JSON header frame, then one raw buffer frame per array. Never pickle.

A pickle from the network runs code, so every message is plain JSON plus typed byte buffers
whose dtype, shape and length are checked before numpy ever looks at them.
"""
from __future__ import annotations

import collections
import json
import logging
import math
import secrets
from dataclasses import dataclass, field
from typing import Any, Callable, Collection, Mapping, Protocol, Sequence

import numpy as np

from ..events import is_evaluator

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
COUNT_MAX = 2**53  # counters and versions (seq, steps, episodes, epochs): exact in a float64, past any run
ID_MAX = 2**31  # |actor id| (an evaluator's is negative: events.evaluator_id)
INCARNATION_MAX = 2**63 - 1
STAT_MAX = 1e15  # |a statistic|: far past any delay, queue or loss, so sums and means of them stay finite
TEXT_MAX = 256  # characters of a string field: ids, tokens, names
ERROR_TEXT_MAX = 16384  # an episode's sim_error (SUMO's message, which may name paths)
LIST_MAX = 4096  # items of a list in a statistic (green shares, one dict per signal)
KEYS_MAX = 256  # keys of an object in a statistic (an episode's metrics, an evaluation row)
STAT_DEPTH = 3  # nesting of a statistic: a row's "signals" is a list of dicts of lists
KIB, MIB = 1 << 10, 1 << 20
DEFAULT_PAYLOAD_BYTES = 256 * MIB  # gradients / transitions of a learner whose layout nobody told the transport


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


_WIRE_DTYPES = {name: _wire_dtype(np.dtype(name)) for name in DTYPES}  # what decode reads each dtype name as


def _view(frame: Any) -> memoryview:
    """Flat byte view of bytes / memoryview / zmq.Frame (duck-typed so this module needs no zmq)."""
    buf = getattr(frame, "buffer", frame)  # zmq.Frame exposes its memory as .buffer
    view = memoryview(buf)
    return view if view.format == "B" and view.ndim == 1 else view.cast("B")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)  # JSON true must not pass as 1


# ---------------------------------------------------------------- what each kind's meta may hold
# A check takes a decoded JSON value and returns None when it is acceptable, else what was expected.
Check = Callable[[Any], "str | None"]


def _integer(lo: int, hi: int) -> Check:
    return lambda v: None if _is_int(v) and lo <= v <= hi else f"an integer in [{lo}, {hi}]"


def _number(lo: float = -STAT_MAX, hi: float = STAT_MAX) -> Check:
    # a JSON number: an int or a float (never a bool); NaN fails the comparison
    return lambda v: (None if (_is_int(v) or isinstance(v, float)) and lo <= v <= hi
                      else f"a finite number in [{lo:g}, {hi:g}]")


def _text(limit: int = TEXT_MAX, none: bool = False) -> Check:
    return lambda v: (None if (none and v is None) or (isinstance(v, str) and len(v) <= limit)
                      else f"a string of at most {limit} characters" + (" or null" if none else ""))


def _flag(v: Any) -> str | None:
    return None if isinstance(v, bool) else "true or false"


_STAT_NUMBER, _STAT_TEXT = _number(), _text()


def _stat(v: Any, depth: int = STAT_DEPTH) -> str | None:
    """A statistic of an episode or an evaluation row: null, a bool, a finite number, a short
    string, or a short list or object of them (green shares; one dict per signal)."""
    if v is None or isinstance(v, bool):
        return None
    if _is_int(v) or isinstance(v, float):
        return _STAT_NUMBER(v)
    if isinstance(v, str):
        return _STAT_TEXT(v)
    if depth and isinstance(v, list) and len(v) <= LIST_MAX:
        return next((p for x in v if (p := _stat(x, depth - 1))), None)
    if depth and isinstance(v, dict) and len(v) <= KEYS_MAX:
        return next((p for k, x in v.items() if (p := _STAT_TEXT(k) or _stat(x, depth - 1))), None)
    return (f"a statistic: null, a bool, a finite number, a string, or a list (<= {LIST_MAX}) or object "
            f"(<= {KEYS_MAX} keys) of them, nested <= {STAT_DEPTH} deep")


@dataclass(frozen=True)
class Fields:
    """The fields of a JSON object: `required` and `optional` ones by name, each with its check;
    any other key must pass `extra` (None: no other key is allowed)."""
    required: Mapping[str, Check]
    optional: Mapping[str, Check] = field(default_factory=dict)
    extra: Check | None = None
    max_keys: int = 64

    def problem(self, obj: Any) -> str | None:
        """What is wrong with `obj` (naming the field), or None."""
        if not isinstance(obj, dict):
            return f"a JSON object, not {type(obj).__name__}"
        if len(obj) > self.max_keys:
            return f"{len(obj)} keys > {self.max_keys}"
        for key in self.required:
            if key not in obj:
                return f"lacks field {key!r}"
        for key, value in obj.items():
            check = self.required.get(key) or self.optional.get(key) or self.extra
            if check is None:
                return f"has unexpected field {str(key)[:40]!r}"
            if (p := check(value)) is not None:
                return f"field {str(key)[:40]!r} should be {p}"
        return None


def _list_of(item: Fields, limit: int, least: int = 0) -> Check:
    def check(v: Any) -> str | None:
        if not isinstance(v, list) or not least <= len(v) <= limit:
            return f"a list of {least} to {limit} objects"
        return next((f"a list whose item {i} {p}" for i, x in enumerate(v) if (p := item.problem(x))), None)
    return check


_COUNT = _integer(0, COUNT_MAX)
_TOKEN = _text(64, none=True)  # the learner incarnation an actor acts for (null before its first parameters)
_PROCESS = {"seq": _integer(1, COUNT_MAX), "incarnation": _integer(0, INCARNATION_MAX)}  # who sent it, in order
_SUMMARY = {k: _STAT_NUMBER for k in ("mean_waiting_time", "mean_queue", "mean_reward", "mean_delay", "mean_time_loss")}
_EPISODE = {**_SUMMARY, "seed": _integer(-(2**63), 2**63 - 1), "sim_error": _text(ERROR_TEXT_MAX),
            "vehicles_finished": _COUNT, "vehicles_pending": _COUNT, "teleports": _COUNT}
# the learner's log line and eval history read the first three of every row
_EVAL_ROW = Fields({k: _SUMMARY[k] for k in ("mean_waiting_time", "mean_queue", "mean_reward")},
                   {**_EPISODE, "epoch": _COUNT, "param_version": _integer(-1, COUNT_MAX), "train_steps": _COUNT,
                        "train_episodes": _COUNT, "params_elapsed_s": _number(0.0), "controller": _text()},
                   extra=_stat, max_keys=KEYS_MAX)


@dataclass(frozen=True)
class Schema:
    """What the meta of one kind may hold, and which ids may send it ("actor", "evaluator":
    events.is_evaluator, or "any")."""
    meta: Fields
    sender: str = "any"


_WORK = Schema(Fields({**_PROCESS, "steps": _COUNT}, {"learner": _TOKEN}, extra=_STAT_NUMBER), "actor")
SCHEMAS: dict[str, Schema] = {
    # an algorithm's loss statistics (A3C) or epsilon (Ape-X) are the numbers beside the shell's fields
    "gradients": _WORK,
    "transitions": _WORK,
    "heartbeat": Schema(Fields(_PROCESS, {"learner": _TOKEN, "steps_total": _COUNT, "episode": _COUNT})),
    # the env's episode metrics: the ones the learner averages typed, any other a statistic
    "episode": Schema(Fields({**_PROCESS, "episode_index": _COUNT}, {"learner": _TOKEN, **_EPISODE}, extra=_stat,
                             max_keys=KEYS_MAX), "actor"),
    "eval": Schema(Fields({**_PROCESS, "epoch": _COUNT, "rows": _list_of(_EVAL_ROW, 10_000, least=1)},
                          {"seconds": _number(0.0), "learner": _TOKEN}), "evaluator"),
    "params": Schema(Fields({}, {"steps": _COUNT, "episodes": _COUNT, "eval_epoch": _COUNT, "elapsed_s": _number(0.0),
                                 "stop": _flag, "config_hash": _text(), "learner": _TOKEN})),
}


def new_incarnation() -> int:
    """A process's incarnation (the number its messages carry beside their seq): random, so that
    nobody who has not read that process's own messages can guess it (a supervisor binds an
    actor's liveness to it), and a restarted process never repeats its predecessor's."""
    return secrets.randbits(62)


def check_meta(kind: str, actor_id: int, meta: dict[str, Any]) -> None:
    """Raise MessageError ("actor_id" or "bad_meta") unless `meta` fits the schema of `kind`."""
    schema = SCHEMAS[kind]
    if schema.sender in ("actor", "evaluator") and is_evaluator(actor_id) != (schema.sender == "evaluator"):
        raise MessageError("actor_id", f"{kind} comes from {'actors' if schema.sender == 'actor' else 'evaluators'}, "
                                       f"not id {actor_id}")
    if (p := schema.meta.problem(meta)) is not None:
        raise MessageError("bad_meta", f"{kind} meta {p}")


# ---------------------------------------------------------------- how many bytes each kind may carry
@dataclass(frozen=True)
class ArraySpec:
    """One array a kind may carry: its dtype and shape (None: any length on that axis, within
    the kind's bytes). An empty array (a zero-length axis) of any allowed dtype also fits."""
    dtype: str
    shape: tuple[int | None, ...]
    required: bool = True

    def max_bytes(self, budget: int) -> int:
        if None in self.shape:
            return budget
        return math.prod(self.shape) * np.dtype(self.dtype).itemsize


@dataclass(frozen=True)
class KindLimit:
    """Caps on one kind: its header frame, and all of its arrays together; `arrays`, when known
    (the learner's model, the replay's batch layout), the only arrays it may carry."""
    header_bytes: int
    array_bytes: int
    arrays: Mapping[str, ArraySpec] | None = None  # None: any names and shapes; {}: no arrays at all

    def frame_bytes(self) -> int:
        """The largest single frame a message of this kind may have."""
        biggest = self.array_bytes
        if self.arrays is not None:
            biggest = max((a.max_bytes(self.array_bytes) for a in self.arrays.values()), default=0)
        return max(self.header_bytes, min(biggest, self.array_bytes))


Limits = Mapping[str, KindLimit]
_NO_ARRAYS: Mapping[str, ArraySpec] = {}
# Without a run's layout: any arrays up to DEFAULT_PAYLOAD_BYTES for the payload kinds; parameters
# up to the format's limit (an actor takes them from its learner); control messages carry none.
DEFAULT_LIMITS: dict[str, KindLimit] = {
    "gradients": KindLimit(64 * KIB, DEFAULT_PAYLOAD_BYTES),
    "transitions": KindLimit(64 * KIB, DEFAULT_PAYLOAD_BYTES),
    "params": KindLimit(MAX_HEADER_BYTES, MAX_ARRAY_BYTES),
    "heartbeat": KindLimit(4 * KIB, 0, _NO_ARRAYS),
    "episode": KindLimit(256 * KIB, 0, _NO_ARRAYS),
    "eval": KindLimit(MAX_HEADER_BYTES, 0, _NO_ARRAYS),
}


def learner_limits(kind: str, arrays: Mapping[str, ArraySpec], array_bytes: int, n_signals: int,
                   eval_episodes: int) -> dict[str, KindLimit]:
    """Caps for a learner whose actors send `kind` with exactly these `arrays` (at most
    `array_bytes` together), for `n_signals` signals and `eval_episodes` rows per evaluation:
    headers sized by what the kind holds (an episode report: ~700 bytes plus ~150 per signal,
    measured on the smoke junction and the 2x2 grid; 16 KiB plus 2 KiB a signal allowed), and
    parameters refused whole (a learner takes none)."""
    per_signal = 2 * KIB
    episode = 16 * KIB + per_signal * n_signals
    out = dict(DEFAULT_LIMITS)
    out.update({
        kind: KindLimit(16 * KIB + sum(len(n) + 128 for n in arrays), array_bytes, dict(arrays)),
        "params": KindLimit(4 * KIB, 0, _NO_ARRAYS),
        "episode": KindLimit(min(episode, MAX_HEADER_BYTES), 0, _NO_ARRAYS),
        "eval": KindLimit(min(8 * KIB + episode * max(1, eval_episodes), MAX_HEADER_BYTES), 0, _NO_ARRAYS),
    })
    for other in {"gradients", "transitions"} - {kind}:  # the other algorithm's payload: never sent to this learner
        out[other] = KindLimit(4 * KIB, 0, _NO_ARRAYS)
    return out


def frame_cap(limits: Limits) -> int:
    """The largest frame any kind may have: what ZeroMQ's MAXMSGSIZE lets through (per frame)."""
    return max(limit.frame_bytes() for limit in limits.values())


def _no_constant(name: str) -> Any:
    raise MessageError("non_finite", f"header holds JSON {name}")  # Python's json accepts NaN and Infinity


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e400 parses to inf
        raise MessageError("non_finite", f"header holds {text[:40]}, which is not a finite float")
    return value


def _parse_header(raw: memoryview) -> dict[str, Any]:
    if raw.nbytes > MAX_HEADER_BYTES:
        raise MessageError("size", f"header is {raw.nbytes} bytes > {MAX_HEADER_BYTES}")
    try:
        header = json.loads(raw.tobytes().decode("utf-8"), parse_constant=_no_constant, parse_float=_finite_float)
    except MessageError:
        raise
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
    if not (-ID_MAX <= header["actor_id"] <= ID_MAX and -1 <= header["param_version"] <= COUNT_MAX
            and len(header["run_id"]) <= TEXT_MAX):
        raise MessageError("bad_header", "actor_id, param_version or run_id out of range")
    return header


def _parse_spec(spec: Any) -> tuple[str, np.dtype, tuple[int, ...], int]:
    if not isinstance(spec, dict) or not isinstance(spec.get("name"), str) or len(spec["name"]) > TEXT_MAX:
        raise MessageError("bad_header", f"array spec {str(spec)[:80]!r} lacks a string name")
    name, dtype_name, shape = spec["name"], spec.get("dtype"), spec.get("shape")
    if dtype_name not in DTYPES:
        raise MessageError("dtype", f"array {name!r} has dtype {dtype_name!r}; allowed: {sorted(DTYPES)}")
    if (not isinstance(shape, list) or len(shape) > MAX_NDIM
            or not all(_is_int(d) and d >= 0 for d in shape)):
        raise MessageError("shape", f"array {name!r} has shape {shape!r}; want a list of ints >= 0")
    dtype = _WIRE_DTYPES[dtype_name]
    nbytes = math.prod(shape) * dtype.itemsize  # Python ints: no overflow on absurd shapes
    if nbytes > MAX_ARRAY_BYTES:
        raise MessageError("size", f"array {name!r} declares {nbytes} bytes > {MAX_ARRAY_BYTES}")
    return name, dtype, tuple(shape), nbytes


def _check_layout(kind: str, layout: Mapping[str, ArraySpec], parsed: list[tuple[str, np.dtype, tuple[int, ...], int]]) -> None:
    """Raise MessageError ("arrays", "dtype", "shape") unless the arrays are the kind's layout."""
    names = {name for name, *_ in parsed}
    missing = [n for n, a in layout.items() if a.required and n not in names]
    unknown = sorted(names - set(layout))
    if missing or unknown:
        raise MessageError("arrays", f"{kind}: missing {missing[:3]}, unexpected {[n[:40] for n in unknown[:3]]}")
    for name, dtype, shape, _ in parsed:
        want = layout[name]
        if 0 in shape:  # empty: holds nothing, whatever its declared dtype and trailing axes
            continue
        if dtype != _WIRE_DTYPES.get(want.dtype):  # not dtype.name: numpy builds that string in Python
            raise MessageError("dtype", f"{kind} array {name!r} is {dtype.name}, not {want.dtype}")
        if len(shape) != len(want.shape) or any(w is not None and w != d for d, w in zip(shape, want.shape)):
            raise MessageError("shape", f"{kind} array {name!r} has shape {list(shape)}, not {list(want.shape)}")


def decode(frames: Sequence[Any], run_id: str | None = None, limits: Limits | None = None) -> Message:
    """Message from frames; arrays are zero-copy (read-only) views of the frame buffers.

    Checked before any array is looked at: the header (fields, no NaN/Infinity), the run, the
    kind, the kind's caps (`limits`, default DEFAULT_LIMITS: header bytes, declared array bytes,
    and the run's array layout where known) and its meta schema (SCHEMAS)."""
    if not frames:
        raise MessageError("bad_header", "no frames")
    head = _view(frames[0])
    header = _parse_header(head)
    if run_id is not None and header["run_id"] != run_id:
        raise MessageError("run_id", f"run_id {header['run_id'][:40]!r} != {run_id!r}")
    kind = header["kind"]
    limit = (DEFAULT_LIMITS if limits is None else limits).get(kind)
    if kind not in KINDS or limit is None:
        raise MessageError("kind", f"unknown kind {kind[:40]!r}")
    if head.nbytes > limit.header_bytes:
        raise MessageError("size", f"{kind} header is {head.nbytes} bytes > {limit.header_bytes}")
    check_meta(kind, header["actor_id"], header["meta"])
    specs = header["arrays"]
    if len(frames) - 1 != len(specs):
        raise MessageError("frame_count", f"{len(frames) - 1} buffer frames for {len(specs)} arrays")
    parsed = [_parse_spec(spec) for spec in specs]
    if len({name for name, *_ in parsed}) != len(parsed):
        raise MessageError("bad_header", "an array name appears twice")
    if limit.arrays is not None:
        _check_layout(kind, limit.arrays, parsed)
    declared = sum(nbytes for *_, nbytes in parsed)
    if declared > limit.array_bytes:
        raise MessageError("size", f"{kind} arrays declare {declared} bytes > {limit.array_bytes}")
    arrays: dict[str, np.ndarray] = {}
    for (name, dtype, shape, nbytes), frame in zip(parsed, frames[1:]):
        buf = _view(frame)
        if buf.nbytes != nbytes:
            raise MessageError("size", f"array {name!r}: {buf.nbytes} bytes, shape {list(shape)} "
                                       f"x {dtype.name} needs {nbytes}")
        arrays[name] = np.frombuffer(buf, dtype=dtype).reshape(shape)
    return Message(kind=kind, run_id=header["run_id"], actor_id=header["actor_id"],
                   param_version=header["param_version"], meta=header["meta"], arrays=arrays)


def check_finite(msg: Message) -> None:
    """Raise MessageError("non_finite") if any float array holds NaN or Inf."""
    for name, arr in msg.arrays.items():
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise MessageError("non_finite", f"{msg.kind} array {name!r} from actor {msg.actor_id}")


def decode_or_drop(frames: Sequence[Any], run_id: str | None, dropped: collections.Counter,
                   log: logging.Logger, source: str,
                   finite_kinds: Collection[str] = FINITE_KINDS, limits: Limits | None = None) -> Message | None:
    """decode() + check_finite(); a bad message is counted by reason, logged, and None returned."""
    try:
        msg = decode(frames, run_id=run_id, limits=limits)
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
