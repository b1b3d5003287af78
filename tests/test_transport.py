"""Transport: wire format, zmq endpoints on loopback, CURVE, and the in-process twin. No SUMO."""
from __future__ import annotations

import json
import logging
import stat
import time

import numpy as np
import pytest
import zmq
from helpers import free_port

from dist_tlc.transport import (CHANNEL_TOPICS, DTYPES, PROTOCOL_VERSION, ActorEndpoint, ClientKeys, InProcHub,
                                InsecureBindError, LearnerEndpoint, Message, MessageError,
                                PortInUseError, ServerKeys, TransportError, TransportTimeout,
                                check_bind_policy, check_finite, decode, encode, generate_keys)

RUN = "run-test"
WORK = {"seq": 1, "incarnation": 1, "steps": 2}  # what every gradient / transitions message's meta holds
BEAT = {"seq": 1, "incarnation": 1}


def grad_msg(version: int = 7, actor_id: int = 3, **arrays: np.ndarray) -> Message:
    arrays = arrays or {"w": np.arange(6, dtype=np.float32).reshape(2, 3), "b": np.ones(3, np.float32)}
    return Message("gradients", RUN, actor_id, version, {**WORK, "loss": 0.5}, arrays)


def params_msg(version: int) -> Message:
    return Message("params", RUN, -1, version, {}, {"w": np.full(4, version, np.float32)})


def with_header(frames: list, **changes) -> list:
    """Re-encode frame 0 with some header fields changed (or removed when set to ...)."""
    header = json.loads(bytes(frames[0]))
    for key, value in changes.items():
        if value is ...:
            header.pop(key)
        else:
            header[key] = value
    return [json.dumps(header).encode(), *frames[1:]]


def with_spec(frames: list, **changes) -> list:
    header = json.loads(bytes(frames[0]))
    header["arrays"][0].update(changes)
    return [json.dumps(header).encode(), *frames[1:]]


def nan_grads() -> list:
    return encode(grad_msg(w=np.array([1.0, np.nan], np.float32)))


def inf_transitions() -> list:
    obs = np.zeros((2, 4, 8, 8), np.uint8)
    return encode(Message("transitions", RUN, 0, 1, WORK, {"obs": obs, "reward": np.array([0.0, np.inf])}))


BAD_CASES = {
    "garbage": ("bad_header", lambda: [b"\xff\xfe\x00 not json at all"]),
    "json_list": ("bad_header", lambda: [b"[1, 2, 3]"]),
    "missing_field": ("bad_header", lambda: with_header(encode(grad_msg()), run_id=...)),
    "bool_actor_id": ("bad_header", lambda: with_header(encode(grad_msg()), actor_id=True)),
    "truncated_multipart": ("frame_count", lambda: encode(grad_msg())[:-1]),
    "extra_frame": ("frame_count", lambda: [*encode(grad_msg()), b"\x00" * 4]),
    "wrong_protocol": ("protocol", lambda: with_header(encode(grad_msg()), protocol=PROTOCOL_VERSION + 1)),
    "wrong_run_id": ("run_id", lambda: encode(Message("gradients", "other-run", 0, 1, {}, {}))),
    "unknown_kind": ("kind", lambda: with_header(encode(grad_msg()), kind="pickle")),
    "size_mismatch": ("size", lambda: [*encode(grad_msg())[:-1], b"\x00" * 11]),
    "bad_dtype": ("dtype", lambda: with_spec(encode(grad_msg()), dtype="object")),
    "negative_shape": ("shape", lambda: with_spec(encode(grad_msg()), shape=[-2, -3])),
    "float_shape": ("shape", lambda: with_spec(encode(grad_msg()), shape=[2.0, 3])),
    "absurd_size": ("size", lambda: with_spec(encode(grad_msg()), shape=[2**20, 2**20])),
    "nan_gradients": ("non_finite", nan_grads),
    "inf_transitions": ("non_finite", inf_transitions),
}


def assert_same(got: Message, sent: Message) -> None:
    assert (got.kind, got.run_id, got.actor_id, got.param_version) == \
           (sent.kind, sent.run_id, sent.actor_id, sent.param_version)
    assert got.meta == sent.meta
    assert sorted(got.arrays) == sorted(sent.arrays)
    for name, arr in sent.arrays.items():
        assert got.arrays[name].dtype.name == arr.dtype.name and got.arrays[name].shape == arr.shape
        np.testing.assert_array_equal(got.arrays[name], arr)


# ---------------------------------------------------------------- wire format

def test_round_trip_dtypes_and_shapes():
    rng = np.random.default_rng(0)
    arrays = {name: (rng.random((3, 4, 5)) * 100).astype(name) for name in sorted(DTYPES)}
    arrays.update(scalar=np.array(2.5), empty=np.zeros((0, 3), np.float32),
                  fortran=np.asfortranarray(rng.random((4, 3))), strided=np.arange(20, dtype=np.int64)[::3],
                  big_endian=np.arange(5, dtype=">f4"))
    msg = Message("transitions", RUN, 2, 11, {**WORK, "epsilon": 0.25}, arrays)
    got = decode(encode(msg), run_id=RUN)
    assert_same(got, msg)
    assert got.arrays["scalar"].shape == () and got.arrays["empty"].shape == (0, 3)
    assert got.arrays["big_endian"].dtype == np.dtype("<f4")
    nested = Message("episode", RUN, 2, 11, {**BEAT, "episode_index": 0, "signals": [{"a": [1, 2.5, None]}], "s": "x"})
    assert_same(decode(encode(nested), run_id=RUN), nested)


def test_round_trip_without_arrays():
    msg = Message("heartbeat", RUN, 5, 0, {**BEAT, "steps_total": 15})
    frames = encode(msg)
    assert len(frames) == 1
    assert_same(decode(frames, run_id=RUN), msg)


def test_encode_and_decode_are_zero_copy():
    arr = np.arange(1000, dtype=np.float32)
    frames = encode(grad_msg(w=arr))
    assert isinstance(frames[1], memoryview) and np.shares_memory(np.asarray(frames[1]), arr)
    received = [bytearray(f) for f in frames]  # a receive buffer
    got = decode(received).arrays["w"]
    assert np.shares_memory(got, np.frombuffer(received[1], np.uint8))


def test_encode_rejects_unsendable():
    with pytest.raises(MessageError) as e:
        encode(grad_msg(w=np.array([object()])))
    assert e.value.reason == "dtype"
    with pytest.raises(MessageError) as e:
        encode(Message("pickle", RUN, 0, 0))
    assert e.value.reason == "kind"
    with pytest.raises(MessageError) as e:
        encode(Message("episode", RUN, 0, 0, {"bad": object()}))
    assert e.value.reason == "bad_header"


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_decode_rejects(case):
    reason, make = BAD_CASES[case]
    with pytest.raises(MessageError) as e:
        msg = decode(make(), run_id=RUN)
        check_finite(msg)
    assert e.value.reason == reason


def test_check_finite_passes_good_and_ignores_ints():
    check_finite(grad_msg())
    check_finite(Message("transitions", RUN, 0, 0, {}, {"a": np.array([2**62], np.int64)}))


# ---------------------------------------------------------------- zmq endpoints (loopback)

@pytest.fixture
def learner():
    with LearnerEndpoint(RUN) as ep:
        yield ep


@pytest.fixture
def raw_push(learner):
    ctx = zmq.Context()
    sock = ctx.socket(zmq.PUSH)
    sock.connect(learner.data_address)
    yield sock
    sock.close(linger=0)
    ctx.term()


def wait_params(actor, publisher, version: int = 0, seconds: float = 3.0) -> Message | None:
    """Publish until the SUB is joined (slow joiner: earlier messages are simply lost)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        publisher(version)
        got = actor.poll_params(timeout_ms=50)
        if got is not None:
            return got
    return None


def test_learner_addresses_are_connectable(learner):
    assert learner.data_address.startswith("tcp://127.0.0.1:")
    assert learner.param_address != learner.data_address


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_learner_drops_bad_then_gets_good(learner, raw_push, case, caplog):
    reason, make = BAD_CASES[case]
    good = grad_msg(version=42)
    raw_push.send_multipart(make())
    raw_push.send_multipart(encode(good))
    with caplog.at_level(logging.WARNING, logger="dist_tlc.transport"):
        got = learner.recv(timeout_ms=3000)
    assert got is not None
    assert_same(got, good)
    assert learner.dropped == {reason: 1}
    assert len([r for r in caplog.records if "dropped bad message" in r.message]) == 1


def test_learner_recv_times_out_empty(learner):
    t0 = time.monotonic()
    assert learner.recv(timeout_ms=100) is None
    assert 0.08 < time.monotonic() - t0 < 1.0


def test_no_zmtp_heartbeats_but_tcp_keepalive_on_every_socket(learner):
    """ZMTP heartbeats + a reader whose pipe is full (the evaluator, busy evaluating while params
    keep coming) make libzmq abort the process ("Assertion failed: _input_stopped", libzmq #3937);
    it killed our evaluator under load. Dead peers are found by TCP keepalive instead."""
    with ActorEndpoint(RUN, learner.data_address, learner.param_address) as actor:
        for sock in (actor._push, actor._sub, learner._pull, learner._pub):
            assert sock.getsockopt(zmq.HEARTBEAT_IVL) == 0
            assert sock.getsockopt(zmq.TCP_KEEPALIVE) == 1 and 0 < sock.getsockopt(zmq.TCP_KEEPALIVE_IDLE) <= 60


def test_actor_to_learner_and_params_back(learner):
    big = np.random.default_rng(1).random((1024, 1024), dtype=np.float32)  # 4 MB: zmq's zero-copy path
    sent = grad_msg(w=big, frames=np.zeros((8, 4, 128, 128), np.uint8))
    with ActorEndpoint(RUN, learner.data_address, learner.param_address) as actor:
        actor.send(sent)
        got = learner.recv(timeout_ms=3000)
        assert got is not None
        assert_same(got, sent)
        params = wait_params(actor, lambda v: learner.publish(params_msg(v)), version=9)
        assert params is not None and params.param_version == 9 and params.kind == "params"


def test_actor_starts_first_and_may_reuse_its_buffers():
    data_port, param_port = free_port(), free_port()
    big = np.ones((1024, 1024), np.float32)  # over pyzmq's copy threshold
    with ActorEndpoint(RUN, f"tcp://127.0.0.1:{data_port}", f"tcp://127.0.0.1:{param_port}") as actor:
        actor.send(grad_msg(w=big))  # queued: no learner yet
        big[:] = -1  # the actor reuses its gradient buffer; what is queued must not change
        with LearnerEndpoint(RUN, data_port=data_port, param_port=param_port) as learner:
            got = learner.recv(timeout_ms=3000)
    assert got is not None and float(got.arrays["w"].min()) == 1.0


def test_poll_params_newest_wins(learner):
    with ActorEndpoint(RUN, learner.data_address, learner.param_address) as actor:
        assert wait_params(actor, lambda v: learner.publish(params_msg(v))) is not None
        actor.poll_params(timeout_ms=100)  # drain warm-up leftovers
        for v in (1, 2, 3):
            learner.publish(params_msg(v))
        time.sleep(0.3)  # let all three land in the SUB queue
        got = actor.poll_params(timeout_ms=1000)
        assert got is not None and got.param_version == 3
        np.testing.assert_array_equal(got.arrays["w"], np.full(4, 3, np.float32))
        assert actor.poll_params(timeout_ms=0) is None


def test_actor_drops_bad_params():
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    port = pub.bind_to_random_port("tcp://127.0.0.1")
    addr = f"tcp://127.0.0.1:{port}"
    try:
        with ActorEndpoint(RUN, addr, addr) as actor:
            topic = CHANNEL_TOPICS["actors"]
            assert wait_params(actor, lambda v: pub.send_multipart([topic, *encode(params_msg(v))])) is not None
            actor.poll_params(timeout_ms=100)
            pub.send_multipart([topic, b"garbage"])
            pub.send_multipart([topic, *encode(Message("params", "other-run", -1, 8, {}, {}))])
            pub.send_multipart([topic, *encode(Message("heartbeat", RUN, -1, 8, BEAT, {}))])
            pub.send_multipart([topic])  # a topic and nothing else
            time.sleep(0.3)
            pub.send_multipart([topic, *encode(params_msg(5))])
            pub.send_multipart(encode(params_msg(6)))  # protocol 1 had no topic frame: filtered out by the SUB
            time.sleep(0.3)
            got = actor.poll_params(timeout_ms=1000)
            assert got is not None and got.param_version == 5
            assert actor.dropped == {"bad_header": 1, "run_id": 1, "unexpected_kind": 1, "topic": 1}
    finally:
        pub.close(linger=0)
        ctx.term()


def test_actor_without_run_id_accepts_any_run_until_set(learner):
    with ActorEndpoint(None, learner.data_address, learner.param_address) as actor:
        got = wait_params(actor, lambda v: learner.publish(params_msg(v)))
        assert got is not None and got.run_id == RUN
        actor.run_id = "another-run"  # now params of RUN are foreign
        time.sleep(0.1)
        actor.poll_params(timeout_ms=100)
        actor.dropped.clear()
        learner.publish(params_msg(1))
        assert actor.poll_params(timeout_ms=500) is None
        assert actor.dropped == {"run_id": 1}


def test_send_times_out_when_learner_absent():
    addr = f"tcp://127.0.0.1:{free_port()}"  # nobody listens there
    with ActorEndpoint(RUN, addr, addr, send_timeout_ms=50, sndhwm=2) as actor:
        t0 = time.monotonic()
        with pytest.raises(TransportTimeout, match=addr):
            for _ in range(100):
                actor.send(grad_msg())
        assert time.monotonic() - t0 < 2.0


def test_bad_actor_address_is_a_clear_error():
    with pytest.raises(TransportError, match="bogus://x"):
        ActorEndpoint(RUN, "bogus://x", "tcp://127.0.0.1:1")


@pytest.mark.parametrize("host", ["0.0.0.0", "*", "10.1.2.3"])
def test_non_loopback_bind_without_keys_refused(host):
    with pytest.raises(InsecureBindError, match=r"dist-tlc keys") as e:
        LearnerEndpoint(RUN, host=host)
    assert "--insecure" in str(e.value)


def test_bind_policy(caplog):
    check_bind_policy("127.0.0.1", None, False)
    check_bind_policy("localhost", None, False)
    with caplog.at_level(logging.WARNING, logger="dist_tlc.transport"):
        check_bind_policy("0.0.0.0", None, True)
    assert any("WITHOUT CURVE" in r.message for r in caplog.records)


def test_localhost_binds_loopback():
    with LearnerEndpoint(RUN, host="localhost") as ep:
        assert ep.data_address.startswith("tcp://localhost:")


def test_ipv6_loopback():
    try:
        learner = LearnerEndpoint(RUN, host="::1")
    except Exception as e:  # some sandboxes have no IPv6 at all
        pytest.skip(f"no IPv6 loopback here: {e}")
    with learner, ActorEndpoint(RUN, learner.data_address, learner.param_address) as actor:
        assert learner.data_address.startswith("tcp://[::1]:")
        actor.send(Message("heartbeat", RUN, 1, 0, BEAT))
        assert learner.recv(timeout_ms=3000) is not None


@pytest.mark.parametrize("which", ["data_port", "param_port"])
def test_port_in_use(learner, which):
    port = int((learner.data_address if which == "data_port" else learner.param_address).rsplit(":", 1)[1])
    with pytest.raises(PortInUseError, match=f"127.0.0.1:{port}"):
        LearnerEndpoint(RUN, **{which: port})


# ---------------------------------------------------------------- CURVE

def test_generate_keys(tmp_path):
    paths = generate_keys(tmp_path / "keys")
    for p in (paths.server_public, paths.server_secret, paths.client_public, paths.client_secret):
        assert p.is_file()
    assert (paths.authorized_dir / "client.key").read_bytes() == paths.client_public.read_bytes()
    assert stat.S_IMODE(paths.server_secret.stat().st_mode) == 0o600
    before = ServerKeys.load(tmp_path / "keys").public
    with pytest.raises(FileExistsError, match="overwrite"):
        generate_keys(tmp_path / "keys")
    generate_keys(tmp_path / "keys", overwrite=True)
    assert ServerKeys.load(tmp_path / "keys").public != before
    client = ClientKeys.load(tmp_path / "keys")
    assert client.secret.decode() not in repr(client)


def test_missing_key_files_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="server.key_secret"):
        ServerKeys.load(tmp_path)
    generate_keys(tmp_path / "k")
    with pytest.raises(FileNotFoundError, match="nowhere.key"):
        ClientKeys.load(tmp_path / "k", server_public_key_path=tmp_path / "nowhere.key")


def test_curve_authorized_client_gets_through(tmp_path):
    generate_keys(tmp_path)
    with LearnerEndpoint(RUN, curve=ServerKeys.load(tmp_path)) as learner, \
            ActorEndpoint(RUN, learner.data_address, learner.param_address,
                          curve=ClientKeys.load(tmp_path)) as actor:
        actor.send(grad_msg(version=4))
        got = learner.recv(timeout_ms=3000)
        assert got is not None and got.param_version == 4
        assert wait_params(actor, lambda v: learner.publish(params_msg(v)), version=2) is not None


def test_curve_rejects_unknown_and_keyless_clients(tmp_path):
    generate_keys(tmp_path / "real")
    generate_keys(tmp_path / "intruder")
    # The intruder knows the server's public key but its own key is not in authorized_clients/.
    intruder_keys = ClientKeys.load(tmp_path / "intruder", tmp_path / "real" / "server.key")
    with LearnerEndpoint(RUN, curve=ServerKeys.load(tmp_path / "real")) as learner:
        intruders = [ActorEndpoint(RUN, learner.data_address, learner.param_address, curve=keys)
                     for keys in (intruder_keys, None)]
        try:
            for actor in intruders:
                actor.send(grad_msg(version=666))
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                learner.publish(params_msg(1))
                assert learner.recv(timeout_ms=50) is None
                assert all(a.poll_params() is None for a in intruders)
        finally:
            for actor in intruders:
                actor.close()


# ---------------------------------------------------------------- in-process twin

def test_inproc_round_trip_and_newest_wins():
    hub = InProcHub(RUN)
    learner, a0, a1 = hub.learner_side(), hub.actor_side(0), hub.actor_side(1)
    m0, m1 = grad_msg(actor_id=0), grad_msg(actor_id=1)
    a0.send(m0)
    a1.send(m1)
    m0.arrays["w"][:] = 99  # the hub copied bytes, as a socket would
    assert_same(learner.recv(), grad_msg(actor_id=0))
    assert_same(learner.recv(), m1)
    t0 = time.monotonic()
    assert learner.recv(timeout_ms=5000) is None and time.monotonic() - t0 < 0.1
    for v in (1, 2, 3):
        learner.publish(params_msg(v))
    late = hub.actor_side(2)  # joined after publishing: sees nothing, like a SUB
    assert a0.poll_params().param_version == 3 and a1.poll_params().param_version == 3
    assert a0.poll_params() is None and late.poll_params() is None
    a1.run_id = "another-run"  # settable like ActorEndpoint.run_id
    learner.publish(params_msg(4))
    assert a1.poll_params() is None and a1.dropped == {"run_id": 1}
    assert late.poll_params().param_version == 4


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_inproc_drops_bad_like_zmq(case):
    reason, make = BAD_CASES[case]
    hub = InProcHub(RUN)
    learner, actor = hub.learner_side(), hub.actor_side(0)
    hub.inject(make())
    actor.send(grad_msg(version=5))
    got = learner.recv()
    assert got is not None and got.param_version == 5
    assert learner.dropped == {reason: 1}


# ---------------------------------------------------------------- channels
def test_broadcast_channels_reach_only_their_subscribers(learner):
    """Actors get every parameter version; the evaluator only its requests (the PUB filters)."""
    with ActorEndpoint(RUN, learner.data_address, learner.param_address) as actor, \
            ActorEndpoint(RUN, learner.data_address, learner.param_address, channel="evaluator") as evaluator:
        got = wait_params(actor, lambda v: learner.publish(params_msg(v)), version=1)
        assert got is not None and got.param_version == 1
        for v in (2, 3):  # fewer than the PUB's high-water mark, so none is dropped
            learner.publish(params_msg(v))
        got = wait_params(evaluator, lambda v: learner.publish(params_msg(v), channel="evaluator"), version=77)
        assert got is not None and got.param_version == 77  # never one of the actors' versions
        time.sleep(0.2)
        assert actor.poll_params().param_version == 3  # and the actor never saw 77
        assert evaluator.poll_params() is None or evaluator.poll_params().param_version == 77
    with pytest.raises(ValueError, match="channel"):
        learner.publish(params_msg(1), channel="everyone")


def test_inproc_channels_like_zmq():
    hub = InProcHub(RUN)
    learner, actor, evaluator = hub.learner_side(), hub.actor_side(0), hub.actor_side(-1, channel="evaluator")
    learner.publish(params_msg(1))
    learner.publish(params_msg(2), channel="evaluator")
    assert actor.poll_params().param_version == 1 and actor.poll_params() is None
    assert evaluator.poll_params().param_version == 2 and evaluator.poll_params() is None
    with pytest.raises(ValueError, match="channel"):
        hub.actor_side(3, channel="nobody")
