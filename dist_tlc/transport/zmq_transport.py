"""ZeroMQ endpoints. Actors PUSH data to the learner's PULL; the learner PUBlishes params to SUBs,
directly or, for a host of actors, through one ParamForwarder (XSUB/XPUB) that the host's actors share.

The learner binds and actors connect, so actors can start, die and restart in any order.
"""
from __future__ import annotations

import collections
import logging
import socket
import threading
import time
from typing import Any

import zmq
from zmq.auth.thread import ThreadAuthenticator
from zmq.utils.monitor import recv_monitor_message

from .messages import (DEFAULT_LIMITS, FINITE_KINDS, MAX_ARRAY_BYTES, Limits, Message, channel_topic, decode_or_drop,
                       encode, frame_cap)
from .security import ClientKeys, ServerKeys

LOG = logging.getLogger("dist_tlc.transport")
LOOPBACK = frozenset({"127.0.0.1", "localhost", "::1"})
WILDCARD = frozenset({"*", "0.0.0.0", "::"})
DATA_HWM = 16  # messages queued per actor pipe; gradients are MBs, and a short queue keeps them fresh
PARAM_HWM = 4  # params are newest-wins: a deep queue only holds stale weights
RECONNECT_IVL_MS = 100  # first retry soon: a restarted learner is back within seconds
RECONNECT_IVL_MAX_MS = 5000  # then back off so a dead learner is not hammered
# A peer host that vanished without closing TCP is noticed by kernel TCP keepalive (about
# IDLE + INTVL * CNT = 60 s), not by ZMTP heartbeats: with ZMTP heartbeats on, a receiver whose
# pipe is full (our evaluator, busy for seconds while params keep coming) stops reading, misses
# the pings, is disconnected, and libzmq then aborts the whole process with
# "Assertion failed: _input_stopped (src/stream_engine_base.cpp)" (libzmq issues #3937, #4767,
# fix proposed in PR #4830). It killed our evaluator five times in two minutes under load.
# Keepalive probes are answered by the peer's kernel even while its application is not reading.
TCP_KEEPALIVE_IDLE_S = 30
TCP_KEEPALIVE_INTVL_S = 10
TCP_KEEPALIVE_CNT = 3
ACTOR_LINGER_MS = 500  # on close, try briefly to flush the last heartbeat/episode, never hang


class TransportError(Exception):
    """Base class for transport setup and send failures."""


class InsecureBindError(TransportError):
    pass


class PortInUseError(TransportError, OSError):
    pass


class TransportTimeout(TransportError, TimeoutError):
    pass


def check_bind_policy(host: str, curve: ServerKeys | None, allow_insecure: bool,
                      log: logging.Logger = LOG) -> None:
    """Loopback needs no keys; anything else needs CURVE keys or an explicit insecure opt-in."""
    if host in LOOPBACK or curve is not None:
        return
    if not allow_insecure:
        raise InsecureBindError(
            f"refusing to bind {host!r} without encryption: anyone who can reach it could inject "
            "gradients or read weights. Generate CURVE keys with `dist-tlc keys DIR` and "
            "pass them, or pass --insecure (allow_insecure=True) on a trusted network.")
    log.warning("binding %s WITHOUT CURVE encryption or authentication (--insecure)", host)


def _url(host: str, port: int | None = None) -> str:
    base = f"tcp://[{host}]" if ":" in host else f"tcp://{host}"  # IPv6 literals need brackets
    return base if port is None else f"{base}:{port}"


def _set_common(sock: zmq.Socket, ipv6: bool) -> None:
    sock.setsockopt(zmq.IPV6, int(ipv6))
    sock.setsockopt(zmq.TCP_KEEPALIVE, 1)
    sock.setsockopt(zmq.TCP_KEEPALIVE_IDLE, TCP_KEEPALIVE_IDLE_S)
    sock.setsockopt(zmq.TCP_KEEPALIVE_INTVL, TCP_KEEPALIVE_INTVL_S)
    sock.setsockopt(zmq.TCP_KEEPALIVE_CNT, TCP_KEEPALIVE_CNT)
    sock.setsockopt(zmq.MAXMSGSIZE, MAX_ARRAY_BYTES + (1 << 20))  # libzmq drops peers sending larger frames


class LearnerEndpoint:
    """Binds PULL (data from actors) and PUB (params to actors).

    limits: what each kind may carry (messages.learner_limits for a run; default DEFAULT_LIMITS).
    The PULL's ZeroMQ MAXMSGSIZE is their largest frame (frame_cap), set before the bind: libzmq
    then refuses a larger frame as its size arrives, before allocating it, and closes that peer's
    connection. MAXMSGSIZE is per frame, so a whole message's bytes are capped by decode()."""

    def __init__(self, run_id: str, host: str = "127.0.0.1", data_port: int = 0, param_port: int = 0,
                 curve: ServerKeys | None = None, allow_insecure: bool = False,
                 log: logging.Logger = LOG, *, advertise_host: str | None = None,
                 finite_kinds: frozenset[str] = FINITE_KINDS, limits: Limits | None = None) -> None:
        check_bind_policy(host, curve, allow_insecure, log)
        self.run_id, self.log, self.finite_kinds = run_id, log, finite_kinds
        self.limits = DEFAULT_LIMITS if limits is None else limits
        self.max_frame_bytes = frame_cap(self.limits) + 4096  # + slack: libzmq counts a frame's bytes exactly
        self.dropped: collections.Counter[str] = collections.Counter()
        self.received = 0
        self._ctx = zmq.Context()  # own context: close() can terminate it without touching others
        self._auth: ThreadAuthenticator | None = None
        self._pull = self._pub = None
        self._pub_monitor: zmq.Socket | None = None
        bind_host = "127.0.0.1" if host == "localhost" else host  # libzmq binds interfaces, not names
        try:
            if curve is not None:  # ZAP handler must run before the first peer handshakes
                self._auth = ThreadAuthenticator(self._ctx, log=log.getChild("auth"))
                self._auth.start()
                self._auth.configure_curve(domain="*", location=str(curve.authorized_dir))
            self._pull = self._socket(zmq.PULL, bind_host, curve)
            self._pull.setsockopt(zmq.RCVHWM, DATA_HWM)
            self._pull.setsockopt(zmq.MAXMSGSIZE, self.max_frame_bytes)  # before the bind: listeners copy options
            self._pub = self._socket(zmq.PUB, bind_host, curve)
            self._pub.setsockopt(zmq.SNDHWM, PARAM_HWM)  # a slow actor misses versions, never stalls us
            # who holds a parameter subscription: one per local actor and evaluator, one per host
            # whose actors share a ParamForwarder (the bandwidth the broadcast costs us)
            self._pub_monitor = self._pub.get_monitor_socket(zmq.EVENT_ACCEPTED | zmq.EVENT_DISCONNECTED)
            self._param_peers: set[int] = set()
            dport = self._bind(self._pull, bind_host, data_port)
            pport = self._bind(self._pub, bind_host, param_port)
        except BaseException:
            self.close()  # never leak sockets, a context or the auth thread on a failed bind
            raise
        public = advertise_host or (socket.gethostname() if host in WILDCARD else host)
        self.data_address, self.param_address = _url(public, dport), _url(public, pport)

    def _socket(self, kind: int, host: str, curve: ServerKeys | None) -> zmq.Socket:
        sock = self._ctx.socket(kind)
        sock.setsockopt(zmq.LINGER, 0)  # at shutdown pending params/data are worthless
        _set_common(sock, ipv6=":" in host)
        if curve is not None:
            sock.curve_secretkey, sock.curve_publickey = curve.secret, curve.public
            sock.curve_server = True
        return sock

    @staticmethod
    def _bind(sock: zmq.Socket, host: str, port: int) -> int:
        try:
            if port == 0:
                return sock.bind_to_random_port(_url(host))
            sock.bind(_url(host, port))
            return port
        except zmq.ZMQBindError as e:  # bind_to_random_port ran out of tries
            raise TransportError(f"no free port on {host}: {e}") from e
        except zmq.ZMQError as e:
            if e.errno == zmq.EADDRINUSE:
                raise PortInUseError(f"{host}:{port} is already in use; pick another port or stop "
                                     "the process holding it") from e
            raise TransportError(f"cannot bind {_url(host, port)}: {e}") from e

    def recv(self, timeout_ms: int | None = 0) -> Message | None:
        """Next good message within timeout_ms (None: wait forever); bad ones are counted and skipped."""
        deadline = None if timeout_ms is None else time.monotonic() + timeout_ms / 1000
        while True:
            left = None if deadline is None else max(0, int((deadline - time.monotonic()) * 1000))
            if not self._pull.poll(left, zmq.POLLIN):
                return None
            frames = self._pull.recv_multipart(copy=False)  # zero-copy: arrays view zmq's buffers
            msg = decode_or_drop(frames, self.run_id, self.dropped, self.log, "learner", self.finite_kinds,
                                 self.limits)
            if msg is not None:
                self.received += 1
                return msg

    def param_peers(self) -> int:
        """How many peers hold a connection to the parameter broadcast now.

        Each copy of a broadcast costs the learner one send per peer: an actor or evaluator
        connected directly is one, and so is a whole host whose actors share a ParamForwarder. A
        connection is counted from its TCP accept (the event that names it: its socket's file
        descriptor) until it closes; one whose CURVE handshake fails is closed at once."""
        if self._pub_monitor is None:
            return 0
        while True:
            try:
                event = recv_monitor_message(self._pub_monitor, zmq.NOBLOCK)
            except zmq.Again:
                break
            if event["event"] == zmq.EVENT_ACCEPTED:
                self._param_peers.add(int(event["value"]))  # value: the connection's file descriptor
            elif event["event"] == zmq.EVENT_DISCONNECTED:
                self._param_peers.discard(int(event["value"]))
        return len(self._param_peers)

    def publish(self, msg: Message, channel: str = "actors") -> None:
        """Broadcast to the subscribers of `channel` ("actors" or "evaluator"), newest wins."""
        # copy=True although state_to_arrays already copies: with zero-copy sends pending, pyzmq's
        # garbage-collector thread and Context.term() can hang at shutdown (pyzmq #65); a 1-in-N hang
        # of the Ctrl-C test under load appeared with copy=False. A 6.5 MB memcpy is ~1 ms.
        self._pub.send_multipart([channel_topic(channel), *encode(msg)], copy=True)

    def close(self) -> None:
        if self._pub_monitor is not None:
            if self._pub is not None:
                self._pub.disable_monitor()
            self._pub_monitor.close(linger=0)
            self._pub_monitor = None
        for sock in (self._pull, self._pub):
            if sock is not None:
                sock.close(linger=0)
        self._pull = self._pub = None
        if self._auth is not None:
            self._auth.stop()
            self._auth = None
        if not self._ctx.closed:
            self._ctx.term()

    def __enter__(self) -> "LearnerEndpoint":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class ActorEndpoint:
    """PUSH to the learner's data address, SUB to its param address.

    run_id=None accepts params of any run (a remote actor learns it from the first params);
    `run_id` is read on every poll, so the caller may set it later. `channel` picks which
    broadcasts arrive: "actors" (every parameter version) or "evaluator" (evaluation requests).
    plain_params: param_address is this host's ParamForwarder on loopback, so the SUB uses no CURVE
    keys there (the data PUSH still does).
    """

    def __init__(self, run_id: str | None, data_address: str, param_address: str,
                 curve: ClientKeys | None = None, log: logging.Logger = LOG, *,
                 send_timeout_ms: int = 10_000, sndhwm: int = DATA_HWM, channel: str = "actors",
                 plain_params: bool = False) -> None:
        self.run_id, self.log, self.data_address = run_id, log, data_address
        self._topic = channel_topic(channel)
        self.send_timeout_ms = send_timeout_ms
        self.dropped: collections.Counter[str] = collections.Counter()
        self._ctx = zmq.Context()
        self._push = self._sub = None
        try:
            self._push = self._socket(zmq.PUSH, data_address, curve)
            # plain_params: the parameters come from this host's ParamForwarder on loopback, without CURVE
            self._sub = self._socket(zmq.SUB, param_address, None if plain_params else curve)
            self._push.setsockopt(zmq.SNDHWM, sndhwm)  # bounds memory while the learner is down
            self._push.setsockopt(zmq.SNDTIMEO, send_timeout_ms)  # then a full queue raises, not hangs
            self._push.setsockopt(zmq.LINGER, ACTOR_LINGER_MS)
            self._sub.setsockopt(zmq.RCVHWM, PARAM_HWM)
            self._sub.setsockopt(zmq.LINGER, 0)
            self._sub.setsockopt(zmq.SUBSCRIBE, self._topic)  # the PUB filters: other channels never arrive
            self._push.connect(data_address)
            self._sub.connect(param_address)
        except zmq.ZMQError as e:
            self.close()  # never leak a context on a bad address or key
            raise TransportError(f"cannot connect to {data_address} / {param_address}: {e}") from e

    def _socket(self, kind: int, address: str, curve: ClientKeys | None) -> zmq.Socket:
        sock = self._ctx.socket(kind)
        _set_common(sock, ipv6=address.startswith("tcp://["))
        sock.setsockopt(zmq.RECONNECT_IVL, RECONNECT_IVL_MS)
        sock.setsockopt(zmq.RECONNECT_IVL_MAX, RECONNECT_IVL_MAX_MS)
        if curve is not None:
            sock.curve_secretkey, sock.curve_publickey = curve.secret, curve.public
            sock.curve_serverkey = curve.server_public
        return sock

    def send(self, msg: Message) -> None:
        """Queue msg for the learner; raise TransportTimeout if the queue stays full too long."""
        try:
            # copy=True: callers may reuse their arrays (e.g. grad buffers) as soon as send returns.
            self._push.send_multipart(encode(msg), copy=True)
        except zmq.Again as e:
            raise TransportTimeout(
                f"actor {msg.actor_id}: could not queue {msg.kind!r} for {self.data_address} within "
                f"{self.send_timeout_ms} ms; the learner is down, unreachable, rejecting our CURVE "
                "key, or not keeping up") from e

    def poll_params(self, timeout_ms: int = 0) -> Message | None:
        """Wait up to timeout_ms for params, drain all pending, and return only the newest."""
        deadline = time.monotonic() + timeout_ms / 1000
        newest: Message | None = None
        while newest is None:
            left = max(0, int((deadline - time.monotonic()) * 1000))
            if not self._sub.poll(left, zmq.POLLIN):
                return None
            while True:  # drain by hand: ZMQ_CONFLATE does not support multipart messages
                try:
                    frames = self._sub.recv_multipart(zmq.NOBLOCK, copy=False)
                except zmq.Again:
                    break
                if len(frames) < 2 or frames[0].bytes != self._topic:  # a peer of another protocol version
                    self.dropped["topic"] += 1
                    continue
                msg = decode_or_drop(frames[1:], self.run_id, self.dropped, self.log, "actor", ())
                if msg is not None and msg.kind != "params":
                    self.dropped["unexpected_kind"] += 1
                elif msg is not None:
                    newest = msg
            if left == 0:
                break
        return newest

    def close(self) -> None:
        for sock in (self._push, self._sub):
            if sock is not None:
                sock.close()  # each socket's LINGER applies
        if not self._ctx.closed:
            self._ctx.term()

    def __enter__(self) -> "ActorEndpoint":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class ParamForwarder:
    """One subscription to the learner's parameter broadcast, shared by every actor of a host.

    Without it the learner sends each broadcast (6.5 MB for the paper's CNN, ~20 a second under
    A3C) once per actor; with it, once per host. ZeroMQ's own pattern: an XSUB socket connects to
    the learner's PUB (with this host's CURVE client keys, if any), an XPUB socket binds on
    loopback for the local actors, and `zmq.proxy` moves frames between them in a thread that
    holds no GIL. Subscriptions travel upstream (XPUB -> XSUB -> PUB), so the learner still
    filters by channel, and XSUB re-subscribes by itself when the learner restarts. High-water
    marks stay newest-wins on both sides: a slow actor misses versions, it never stalls the others.
    """

    def __init__(self, upstream: str, curve: ClientKeys | None = None, log: logging.Logger = LOG) -> None:
        self.upstream, self.log = upstream, log
        self._ctx = zmq.Context()
        self._xsub = self._xpub = None
        try:
            self._xsub = self._ctx.socket(zmq.XSUB)
            _set_common(self._xsub, ipv6=upstream.startswith("tcp://["))
            self._xsub.setsockopt(zmq.RECONNECT_IVL, RECONNECT_IVL_MS)
            self._xsub.setsockopt(zmq.RECONNECT_IVL_MAX, RECONNECT_IVL_MAX_MS)
            self._xsub.setsockopt(zmq.RCVHWM, PARAM_HWM)
            self._xsub.setsockopt(zmq.LINGER, 0)
            if curve is not None:
                self._xsub.curve_secretkey, self._xsub.curve_publickey = curve.secret, curve.public
                self._xsub.curve_serverkey = curve.server_public
            self._xpub = self._ctx.socket(zmq.XPUB)
            _set_common(self._xpub, ipv6=False)
            self._xpub.setsockopt(zmq.SNDHWM, PARAM_HWM)
            self._xpub.setsockopt(zmq.LINGER, 0)
            port = self._xpub.bind_to_random_port("tcp://127.0.0.1")  # loopback only: no keys needed
            self._xsub.connect(upstream)
        except zmq.ZMQError as e:
            self._close_sockets()
            self._ctx.term()
            raise TransportError(f"parameter forwarder for {upstream}: {e}") from e
        self.address = _url("127.0.0.1", port)
        self._thread = threading.Thread(target=self._run, name="dist_tlc-param-forwarder", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            zmq.proxy(self._xsub, self._xpub)
        except zmq.ZMQError as e:  # ETERM: close() terminated the context, the normal way out
            if e.errno != zmq.ETERM:
                self.log.error("parameter forwarder for %s stopped: %s", self.upstream, e)
        finally:
            self._close_sockets()  # in this thread: the sockets are this thread's while the proxy runs

    def _close_sockets(self) -> None:
        for sock in (self._xsub, self._xpub):
            if sock is not None and not sock.closed:
                sock.close(linger=0)

    def close(self) -> None:
        if not self._ctx.closed:
            self._ctx.term()  # the proxy returns ETERM, its thread closes the sockets, term returns
        self._thread.join(5)

    def __enter__(self) -> "ParamForwarder":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
