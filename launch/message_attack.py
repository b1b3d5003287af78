#!/usr/bin/env python
"""The learner's memory under oversized messages (docs/reliability.md, "Malformed messages").

    python launch/message_attack.py [--messages 3] [--mib 512] [--split] [--checkout DIR]

Starts a learner process as `train` builds it (the paper's CNN, A3C, the run's message limits
where the checkout has them, glibc keeping freed memory as the learner does), then sends it, from
a raw PUSH on loopback while it is busy for --pause s, --messages messages of --mib MiB each: one
gradient array in one frame, or with --split in frames of 6 MiB (each under the learner's
per-frame cap). Prints the learner's RSS before, its peak (VmHWM) and at the end, and what it
received and dropped. --checkout DIR runs another checkout's
dist_tlc (e.g. a `git worktree` of an older commit) for a before/after comparison.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FRAME_MIB = 6.0  # --split: frames of this size, below the per-frame cap the paper model gives (6.13 MiB)


def _use_checkout(path: str) -> None:
    """Import dist_tlc from `path`, not from the installed (editable) package."""
    if path:
        sys.meta_path[:] = [f for f in sys.meta_path if not getattr(f, "__module__", "").startswith("__editable__")]
        sys.path.insert(0, str(Path(path).resolve()))


def serve(checkout: str, seconds: float, pause: float) -> None:
    """The learner process: build, print its data address, stay busy `pause` s (as in a checkpoint
    or a slow update: messages queue meanwhile), step for `seconds`, print what it saw."""
    _use_checkout(checkout)
    import tempfile

    from dist_tlc import wiring
    from dist_tlc.config import load_config
    from dist_tlc.rundir import RunDir
    from dist_tlc.transport import LearnerEndpoint

    wiring._keep_freed_memory()  # as run_distributed does
    cfg = load_config(ROOT / "configs" / "smoke.toml", {"train.algo": "a3c", "train.eval_every_episodes": 0,
                                                      "train.tensorboard": False, "train.log_every_seconds": 600.0})
    limits = wiring.message_limits(cfg) if hasattr(wiring, "message_limits") else None
    endpoint = LearnerEndpoint("attack", **({"limits": limits} if limits is not None else {}))
    with tempfile.TemporaryDirectory() as d:
        learner = wiring.make_learner(cfg, endpoint, RunDir(Path(d) / "run"), "attack", echo=False)
        print(json.dumps({"address": endpoint.data_address, "max_frame": getattr(endpoint, "max_frame_bytes", None)}),
              flush=True)
        time.sleep(pause)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            learner.step(timeout_ms=20)
        print(json.dumps({"dropped": dict(learner.dropped), "transport": dict(endpoint.dropped),
                          "received": endpoint.received, **rss("self")}), flush=True)
    endpoint.close()


def rss(pid: int | str) -> dict[str, int]:
    """VmRSS and VmHWM (peak) of process `pid` ("self": this one), in MiB."""
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0]) // 1024
    return out


def attack(args: argparse.Namespace) -> dict:
    import numpy as np
    import zmq

    learner = subprocess.Popen([sys.executable, __file__, "--serve", "--checkout", args.checkout or "",
                                "--seconds", str(args.seconds), "--pause", str(args.pause)],
                               stdout=subprocess.PIPE, text=True)
    try:
        hello = json.loads(learner.stdout.readline())
        before = rss(learner.pid)
        ctx = zmq.Context()
        push = ctx.socket(zmq.PUSH)
        push.setsockopt(zmq.LINGER, 0)
        push.setsockopt(zmq.SNDHWM, 0)  # queue everything: the attacker does not care about memory
        push.connect(hello["address"])
        nbytes = args.mib << 20
        payload = np.zeros(nbytes, np.uint8)  # one buffer, sent without copying
        if args.split:
            step = int(FRAME_MIB * (1 << 20))
            frames = [memoryview(payload)[i:i + step] for i in range(0, nbytes, step)]
        else:
            frames = [memoryview(payload)]
        header = {"protocol": 3, "run_id": "attack", "kind": "gradients", "actor_id": 0, "param_version": 0,
                  "meta": {"seq": 1, "incarnation": 1, "steps": 1},
                  "arrays": [{"name": f"a{i}", "dtype": "uint8", "shape": [len(f)]} for i, f in enumerate(frames)]}
        for k in range(args.messages):
            header["meta"]["seq"] = k + 1
            push.send_multipart([json.dumps(header).encode(), *frames], copy=False)
        end = json.loads(learner.stdout.readline())  # after --seconds: what it received, dropped, its memory
        push.close(linger=0)
        ctx.term()
        return {"messages": args.messages, "mib_each": args.mib, "frames_each": len(frames),
                "max_frame": hello["max_frame"], "rss_before_mib": before["VmRSS"], "peak_mib": end.pop("VmHWM"),
                "rss_after_mib": end.pop("VmRSS"), **end}
    finally:
        learner.wait(timeout=60)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--messages", type=int, default=3)
    p.add_argument("--mib", type=int, default=512)
    p.add_argument("--split", action="store_true", help=f"send each message as frames of {FRAME_MIB} MiB")
    p.add_argument("--checkout", default="", help="run this checkout's dist_tlc (default: this one)")
    p.add_argument("--seconds", type=float, default=10.0, help="how long the learner steps after its pause")
    p.add_argument("--pause", type=float, default=5.0, help="the learner is busy this long as the messages arrive")
    p.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.serve:
        serve(args.checkout, args.seconds, args.pause)
    else:
        print(json.dumps(attack(args)))


if __name__ == "__main__":
    main()
