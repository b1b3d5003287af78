"""The learner loop thread's CPU per Ape-X transition batch, through the real learner.

    python -m dist_tlc.tools.bench.ingest [--capacity 100000] [--full] [--batches 2000]

`bench scale` gives the ingest cost only as what is left of the bare loop's updates, which a
loaded machine blurs. This times it directly, in CPU seconds of the one thread (time.thread_time,
so other processes on the machine inflate it only through caches): a real `Learner` over a real
`LearnerEndpoint` (tcp on loopback), the canned batches of `bench scale` (the real actor core's,
from 64 actor ids in turn) queued by a PUSH socket in this process, then per batch
`LearnerEndpoint.recv` (zmq and decode) and `Learner.handle` (sequence, token, `on_message`,
`replay.add`), and one `update()` every 12 batches (about 32 actors' rate against 19 updates/s),
so that the replay and the caches see what the loop does. `--full` first fills the replay until
every frame slot has been written once (a run past its first minutes); without it the batches
land in fresh memory, as in `bench scale`'s windows. Prints one JSON line: ms per batch (and
its parts), ms per update, and 1 - rate x ms (the share of a core left to updates at 16, 32 and
64 actors of `bench scale`'s default rate: what its efficiency column would read on an idle core).
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable

ACTORS = 64
BATCHES_PER_UPDATE = 12


def _timed(totals: Counter, name: str, fn: Callable) -> Callable:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.thread_time()
        try:
            return fn(*args, **kwargs)
        finally:
            totals[name] += time.thread_time() - t
    return wrapper


def measure_ingest(capacity: int, full: bool, batches: int, seed: int = 0, prefault: bool = False) -> dict[str, Any]:
    import torch
    import zmq

    from ... import wiring
    from ...rundir import RunDir
    from ...transport import zmq_transport
    from ...transport.messages import Message, encode
    from .scale import _prefill, build_canned, default_rate, sweep_config

    torch.set_num_threads(1)  # as the learner process
    wiring._keep_freed_memory()
    with tempfile.TemporaryDirectory(prefix="dist_tlc_bench_ingest_") as tmp:
        cfg = sweep_config("apex", None, seed, tmp, {"apex.capacity": capacity, "apex.prefault": prefault})
        canned, _ = build_canned(cfg, seed)
        rd = RunDir(Path(tmp) / "run")
        rd.write_config(cfg)
        endpoint = zmq_transport.LearnerEndpoint("ingest", "127.0.0.1", 0, 0)
        push = zmq.Context.instance().socket(zmq.PUSH)
        try:
            learner = wiring.make_learner(cfg, endpoint, rd, "ingest", echo=False)
            core, replay = learner.core, learner.core.replay
            if prefault:  # measured once the ring is resident, as a run's ingest is a few seconds after start
                replay.prefaulted.wait()
            _prefill(core, cfg, canned, "ingest", full)
            push.set_hwm(0)  # every batch queued up front; the zero-copy sends keep `frames` alive
            push.connect(endpoint.data_address)
            frames = []
            for i in range(batches):
                actor, k = i % ACTORS, i // ACTORS
                meta = {**canned.meta_for(k), "seq": k + 1, "incarnation": 7, "learner": learner.incarnation}
                frames.append([bytes(f) for f in encode(Message("transitions", "ingest", actor, 0, meta,
                                                                canned.arrays_for(k)))])
            for f in frames:
                push.send_multipart(f, copy=False)
            time.sleep(1.0)
            parts: Counter = Counter()
            decode = zmq_transport.decode_or_drop
            zmq_transport.decode_or_drop = _timed(parts, "decode", decode)
            core.on_message = _timed(parts, "on_message", core.on_message)
            try:
                got = updates = 0
                recv = handle = update = 0.0
                while got < batches:
                    t0 = time.thread_time()
                    msg = endpoint.recv(5000)
                    if msg is None:
                        break
                    t1 = time.thread_time()
                    learner.handle(msg)
                    t2 = time.thread_time()
                    recv, handle, got = recv + t1 - t0, handle + t2 - t1, got + 1
                    if got % BATCHES_PER_UPDATE == 0:
                        core.update()
                        update, updates = update + time.thread_time() - t2, updates + 1
            finally:
                zmq_transport.decode_or_drop = decode
        finally:
            push.close(0)
            endpoint.close()
    ms = 1e3 * (recv + handle) / max(got, 1)
    rate = default_rate(cfg)
    return {"capacity": capacity, "full": full, "prefault": replay.prefault_ok if prefault else False, "batches": got, "accepted": sum(learner.contributions.values()),
            "dropped": dict(learner.dropped), "replay_skipped": replay.skipped,
            "ingest_ms_per_batch": ms, "recv_ms": 1e3 * recv / max(got, 1), "handle_ms": 1e3 * handle / max(got, 1),
            **{f"{k}_ms": 1e3 * v / max(got, 1) for k, v in parts.items()},
            "update_ms": 1e3 * update / max(updates, 1),
            "core_left_for_updates": {n: 1 - n * rate * ms / 1e3 for n in (16, 32, 64)}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m dist_tlc.tools.bench.ingest", description=__doc__.split("\n\n")[0])
    p.add_argument("--capacity", type=int, default=100_000, help="apex.capacity (default that of apex_tuned)")
    p.add_argument("--full", action="store_true", help="fill the replay's frame ring once before measuring")
    p.add_argument("--batches", type=int, default=2000, help="batches timed (default 2000)")
    p.add_argument("--prefault", action="store_true", help="apex.prefault: the frame ring faulted in first")
    args = p.parse_args(argv)
    print(json.dumps(measure_ingest(args.capacity, args.full, args.batches, prefault=args.prefault)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
