#!/usr/bin/env python
"""What a checkout's learner does with each malformed message of tests/test_fuzz_messages.py.

    git worktree add /tmp/before 2d1d175          # e.g. the commit before the message schema
    python launch/fuzz_checkout.py --checkout /tmp/before --algo a3c
    python launch/fuzz_checkout.py --algo apex     # this checkout

Builds that checkout's learner on a real ZeroMQ endpoint (its message limits where it has them),
sends each malformation of the test's MALFORMED list followed by a valid heartbeat, and prints one
JSON object: malformation -> "dropped <reason>", "accepted" (with the steps it added to the
budget, if any) or "crash: <exception>" (the learner's step raised). The test asserts the
current checkout's answers; this script is for the "before" column of docs/reliability.md.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parent.parent
# the caps of the current checkout's smoke-vector run, for the malformations sized just past them
# (a checkout without limits has none of its own)
PRESENT_CAPS = {"heartbeat": 4096, "episode": 18432, "transitions": 1610, "max_frame": 30720}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkout", default="", help="the checkout whose dist_tlc runs (default: this one)")
    p.add_argument("--algo", default="a3c", choices=["a3c", "apex"])
    args = p.parse_args()
    if args.checkout:  # import that checkout's dist_tlc, not the installed (editable) one
        sys.meta_path[:] = [f for f in sys.meta_path if not getattr(f, "__module__", "").startswith("__editable__")]
        sys.path.insert(0, str(Path(args.checkout).resolve()))
    sys.path.insert(0, str(ROOT / "tests"))
    import dist_tlc.wiring as wiring
    has_limits = hasattr(wiring, "message_limits")
    if not has_limits:
        wiring.message_limits = lambda cfg: None  # what the test module imports
    import test_fuzz_messages as t
    from dist_tlc.config import load_config
    from dist_tlc.rundir import RunDir
    from dist_tlc.transport import LearnerEndpoint

    cfg = load_config(t.SMOKE, t.run_overrides(args.algo))
    endpoint = (LearnerEndpoint(t.RUN, limits=wiring.message_limits(cfg)) if has_limits else LearnerEndpoint(t.RUN))
    if not has_limits:
        caps = PRESENT_CAPS
        endpoint.limits = {"heartbeat": SimpleNamespace(header_bytes=caps["heartbeat"]),
                           "episode": SimpleNamespace(header_bytes=caps["episode"]),
                           "transitions": SimpleNamespace(array_bytes=caps["transitions"])}
        endpoint.max_frame_bytes = caps["max_frame"]
    learner = wiring.make_learner(cfg, endpoint, RunDir(Path(tempfile.mkdtemp()) / "run"), t.RUN, echo=False)
    if hasattr(learner, "process_started"):
        learner.process_started(t.ACTOR, t.ACTOR_INC)
        learner.process_started(t.EVALUATOR_ID, t.EVAL_INC)
    s = t.Sender(learner, endpoint, args.algo)

    def drops() -> Counter:  # an older learner kept the transport's drops apart
        return Counter(learner.dropped) + (Counter() if has_limits else Counter(endpoint.dropped))

    def pump() -> str | None:
        deadline = time.monotonic() + 10
        while endpoint.received + sum(endpoint.dropped.values()) < s.sent and time.monotonic() < deadline:
            try:
                learner.step(timeout_ms=20)
            except Exception as e:  # noqa: BLE001 - what this script reports
                return f"crash: {type(e).__name__}: {str(e)[:80]}"
        return None

    for _ in range(3):
        s.send_valid(learner.algo.message_kind)
        s.send_valid("episode")
    pump()
    out = {}
    for name, _, make in t.MALFORMED:
        frames = make(s)
        if frames is None:
            continue
        before, steps = drops(), learner.steps
        s.send(frames)
        crash = pump()
        new = drops() - before
        added = f" (steps {learner.steps - steps:+d})" if learner.steps != steps else ""
        out[name] = crash or (f"dropped {','.join(new)}" if new else f"accepted{added}")
        s.send_valid("heartbeat")
        pump()
    s.close()
    endpoint.close()
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
