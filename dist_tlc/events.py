"""A run's events: `events.jsonl` in the run directory, one JSON object per line, appended as
things happen. It is the interface for tools (the soak, the report); `log.txt` is for people.

Every event has "event" (its kind), "wall" (Unix time) and, where the learner knows it,
"time_s" (seconds of the run, as in metrics.csv). The kinds and their fields:

    start       run_id, algo, mode ("debug" | "distributed"), workers, code, [address]
    resume      checkpoint, steps, updates, rolled_back {table: rows moved to <table>.rolled_back.csv}
    warm_start  teacher, episodes, seeds, teacher_mean_delay, agreement_held_out, agreement_train, samples,
                held_out_samples, imitation_loss, value_loss, seconds   (warm_start.teacher: before the first parameters)
    warm_start_resumed restored, [why ("faded": the anchor could no longer step)], [weight, rearms,
                same_demonstrations]   (--resume of a run with warm_start.keep_weight: its anchor, re-recorded)
    restart     process, actor_id, why, exit_code, restarts_in_window   (a dead or silent process)
    gave_up     process, actor_id, why, exit_code, restarts_in_window   (left down)
    failed      why, [process, last_error]                               (the run cannot make progress)
                [error, emergency_checkpoint]   (the learner's own error: the checkpoint written after it, or null)
    eval        epoch, param_version, episodes, mean_waiting_time, mean_queue, mean_reward, mean_delay,
                evaluator (its index: 0 .. train.evaluators - 1)
    eval_skipped epoch, why ("not_requested": not a multiple of train.eval_every_epochs, by design;
                "evaluators_busy": every evaluator was busy and a newer epoch ended first; "evaluators_down":
                every evaluator was left down), [superseded_by]
    best        epoch, metric, value, episodes, param_version, steps, time_s  (checkpoints/best.pt replaced)
    checkpoint  updates, steps, file, [emergency]  (emergency: the error it was written after)
    param_peers n       (peers holding the parameter broadcast now: local actors, the evaluator, one per forwarder host)
    done        why ("budget" | "signal" | "interrupted" | "failed" | "stopped"), [signal: "SIGTERM" | "SIGINT"],
                steps, episodes, updates, seconds, dropped {reason: n} (what the transport refused and
                what the learner did), seq_gaps,
                eval_unanswered (requested epochs still being evaluated, or waiting, at the end)

Process names are the Linux names the processes give themselves (ps, top), here in one place.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Iterable

EVENTS_FILE = "events.jsonl"
LEARNER_PROCESS = "dtlc-learner"
ACTOR_PROCESS_PREFIX = "dtlc-actor-"
EVALUATOR_PROCESS = "dtlc-evaluator"  # the first evaluator (the only one unless train.evaluators > 1)
EVALUATOR_PROCESS_PREFIX = "dtlc-eval"  # every evaluator's name starts with it (the others: dtlc-eval-1, ...)
# Evaluators and actors share one id space, the `actor_id` of every message and the supervisor's keys:
# actors are 0, 1, ... and evaluator k (0, 1, ...) is -1 - k. The three helpers below are the only
# code that builds or tests that sign; everything else asks them.
EVALUATOR_ID = -1  # evaluator 0's id (the only evaluator unless train.evaluators > 1)


def is_evaluator(actor_id: int) -> bool:
    """Whether an id where actor ids are expected is an evaluator's (-1, -2, ...) rather than an actor's."""
    return actor_id <= EVALUATOR_ID


def evaluator_id(index: int) -> int:
    """The id of evaluator `index` (0, 1, ...): -1, -2, ...; evaluator 0 keeps the id the only
    evaluator always had."""
    if index < 0:
        raise ValueError(f"evaluator index {index} < 0")
    return EVALUATOR_ID - index


def evaluator_index(actor_id: int) -> int | None:
    """The evaluator index behind an id (-1 -> 0, -2 -> 1, ...), or None for an actor's id."""
    return EVALUATOR_ID - actor_id if is_evaluator(actor_id) else None


def process_name(actor_id: int) -> str:
    """The process name of an actor, or of an evaluator (EVALUATOR_ID and the ids below it).
    Linux keeps 15 bytes of a name: "dtlc-eval-12345" still fits, "dtlc-evaluator-1" would not."""
    index = evaluator_index(actor_id)
    if index is None:
        return f"{ACTOR_PROCESS_PREFIX}{actor_id}"
    return EVALUATOR_PROCESS if index == 0 else f"{EVALUATOR_PROCESS_PREFIX}-{index}"


def append_event(run_dir: str | Path, event: str, **fields: Any) -> dict[str, Any]:
    row = {"event": event, "wall": round(time.time(), 3), **fields}
    with open(Path(run_dir) / EVENTS_FILE, "a") as f:
        f.write(json.dumps(row, default=str) + "\n")
    return row


def read_events(run_dir: str | Path, kinds: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Every event of a run (or those of `kinds`), in order; a line being written as we read is skipped."""
    path = Path(run_dir) / EVENTS_FILE
    if not path.is_file():
        return []
    wanted = set(kinds) if kinds is not None else None
    out = []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and (wanted is None or row.get("event") in wanted):
            out.append(row)
    return out
