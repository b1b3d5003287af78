"""The learner: applies what actors send, publishes parameters, keeps the run's books.

`Learner` is the shell: it receives, hands work to the core, publishes (float16 on the wire where
that loses nothing), keeps the run's counters and checkpoints them with every random stream, and
stops at the budget or on a signal. Its parts, each alone: `liveness.Senders` (who may speak, in
order: duplicates, sequence gaps, liveness for the supervisor), `eval_schedule.EvalSchedule`
(which epochs are evaluated by whom, the history, checkpoints/best.pt) and `books.Books` (CSV
rows, log lines, events, the progress line; `books.Clock`: the budgets). The algorithm is a
`LearnerCore` (algos/core.py) built from the `ALGOS` entry, whose `message_kind` and `on_policy`
tell the shell what to pass it and what to drop across a learner restart.
"""
from __future__ import annotations

import contextlib
import json
import random
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import torch

from .algos.core import Algo, LearnerCore
from .books import Books, Clock, Drops, Progress
from .config import Config, ConfigError
from .eval_schedule import EvalPool, EvalSchedule
from .events import is_evaluator
from .liveness import Senders
from .models import state_to_arrays
from .rundir import CheckpointError, RestoreError, RunDir, one_line
from .transport import Message
from .transport.messages import LearnerTransport

__all__ = ["EvalPool", "ForSupervisor", "Learner", "resolve_device"]  # EvalPool: its home is eval_schedule.py


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("train.device = 'cuda' but torch sees no CUDA device; use 'auto' or 'cpu'")
    return torch.device(name)


class Learner:
    """Shell: receive, apply, publish, evaluate-on-schedule, log, checkpoint, stop at the budget."""

    PUBLISH_EVERY_SECONDS = 1.0  # also re-publish on a timer so late or restarted actors get parameters
    EVAL_REPEAT_SECONDS = 3.0  # re-send an unanswered evaluation request (PUB/SUB may drop; a restarted evaluator)

    def __init__(self, cfg: Config, algo: Algo, core: LearnerCore, transport: LearnerTransport, rundir: RunDir,
                 run_id: str, resume: dict[str, Any] | None = None, echo: bool = True, evaluators: int | None = None):
        """evaluators: how many evaluators answer this learner (ids events.evaluator_id(k); channels "evaluator",
        "evaluator/1", ...); None: train.evaluators. The debug loop has one whatever the config says."""
        self.cfg, self.algo, self.core, self.transport, self.rundir, self.run_id = cfg, algo, core, transport, rundir, run_id
        self.echo = echo
        self.hash = cfg.fingerprint()
        self.steps = 0
        self.episodes = 0
        self.eval_epoch = 0
        self.actor_episodes: dict[int, int] = {}
        elapsed_before, restored_history = 0.0, []  # a resumed run's: earlier segments' seconds, evaluations
        self.contributions: Counter[int] = Counter()  # actor id -> messages applied, over the whole run
        # A fresh token per learner process, sent with the parameters and echoed by actors in their
        # messages: after a restart (--resume) the update counter goes back to the checkpoint, so a
        # gradient an actor computed against the dead learner's parameters can carry a version the
        # new learner also reaches. The token tells them apart; such gradients are dropped.
        self.incarnation = uuid.uuid4().hex[:12]
        if resume is not None:
            try:
                elapsed_before, restored_history = self._restore(resume)
            except Exception as e:  # noqa: BLE001 - whatever does not fit: --resume tries the previous checkpoint
                raise RestoreError(one_line(e)) from e
        if cfg.train.writes_tensorboard:
            from .tensorboard import TensorBoardSink
            rundir.sinks.append(TensorBoardSink(rundir.path))
        self.clock = Clock(cfg.train, elapsed_before, self.steps)
        self.failure: str | None = None  # set by fail(): the run ended because it could not make progress
        # who sends, in order (duplicates, gaps), the processes the supervisor started, and liveness;
        # the same dicts under the names tests and tools read
        self.senders = Senders(int(resume["counters"].get("seq_gaps", 0)) if resume else 0)
        self.last_seen, self.last_work = self.senders.last_seen, self.senders.last_work
        self.processes, self._last_seq = self.senders.processes, self.senders.last_seq
        self.max_message_steps = algo.decisions_per_message(cfg)  # what one message can spend of the budget
        self._published_version = -1
        self._published_at = 0.0
        # the run's books (CSV rows, log lines, events, the progress line) and what was dropped
        self.books = Books(rundir, echo, cfg.train.log_every_seconds, core.metric_names, self.steps, core.updates)
        self.drops = Drops(self.books)
        self.dropped = self.drops.counts
        # evaluation requests (parameters as they were when each epoch ended, and who evaluates
        # which), their answers, the history and checkpoints/best.pt
        self.evaluation = EvalSchedule(
            cfg, self.books, rundir, run_id, self.clock, cfg.train.evaluators if evaluators is None else evaluators,
            self.EVAL_REPEAT_SECONDS, lambda msg, channel: self.transport.publish(msg, channel=channel),
            history=restored_history)
        self._last_ckpt_updates = self.core.updates
        self.stop_requested = False
        self.stopped_by: str | None = None  # the signal that asked for the stop (request_stop), if one did
        # what wiring ran this learner with, for tests and post-mortems: run_debug's actor, run_distributed's
        # Supervisor (both are built after the learner, from what it restored)
        self.debug_actor: Any = None
        self.supervisor: Any = None

    @property
    def seq_gaps(self) -> int:
        """Messages missing from a sender's sequence, over the whole run (liveness.Senders)."""
        return self.senders.seq_gaps

    # the evaluation's books, as tests and tools read them
    @property
    def evals(self) -> EvalPool:
        return self.evaluation.pool

    @property
    def eval_history(self) -> list[dict]:
        return self.evaluation.history

    @property
    def best(self) -> dict[str, Any]:
        return self.evaluation.best

    @property
    def eval_skipped(self) -> Counter[str]:
        return self.evaluation.skipped

    # ------------------------------------------------------------- parameters
    def publish(self, force: bool = False, stop: bool = False) -> None:
        now = time.monotonic()
        due = self.core.updates - self._published_version >= self.cfg.train.publish_every
        if not (force or stop or due or now - self._published_at >= self.PUBLISH_EVERY_SECONDS):
            return
        msg = self._params_message(stop)
        self.transport.publish(self._on_the_wire(msg), channel="actors")
        if stop:  # each evaluator listens on its own channel
            for channel in self.evaluation.channels():
                self.transport.publish(msg, channel=channel)
        self._published_version, self._published_at = self.core.updates, now

    def _on_the_wire(self, msg: Message) -> Message:
        """The actors' copy of a broadcast in transport.param_dtype. float16 halves the bytes; an
        array with a value beyond float16's range (65504) goes as float32 rather than as inf."""
        if self.cfg.transport.param_dtype == "float32":
            return msg
        arrays = {}
        for name, a in msg.arrays.items():
            with np.errstate(over="ignore"):  # an out-of-range value becomes inf: checked next
                half = a.astype(np.float16) if a.dtype == np.float32 else a
            arrays[name] = half if half is a or np.isfinite(half).all() else a
        return Message(msg.kind, msg.run_id, msg.actor_id, msg.param_version, meta=msg.meta, arrays=arrays)

    def _params_message(self, stop: bool) -> Message:
        """The current parameters (a fresh copy) with the run's counters, as actors and the evaluator read them."""
        meta = {"steps": self.steps, "episodes": self.episodes, "eval_epoch": self.eval_epoch,
                "elapsed_s": round(self.elapsed, 2), "stop": stop, "config_hash": self.hash,
                "learner": self.incarnation}
        return Message("params", self.run_id, 0, self.core.updates, meta=meta, arrays=state_to_arrays(self.core.model))

    def request_eval(self, new_epoch: bool = False, now: float | None = None) -> None:
        """At the end of an epoch (new_epoch), hand EvalSchedule a snapshot of the parameters as
        they are now (taken only if train.eval_every_epochs asks for the epoch); then send what is
        due (EvalSchedule.send_due)."""
        now = time.monotonic() if now is None else now
        if new_epoch:
            self.evaluation.epoch_ended(self.eval_epoch, lambda: self._params_message(stop=False))
        self.evaluation.send_due(now)

    def evaluator_lost(self, eid: int, down: bool = False) -> None:
        """The supervisor's word that evaluator `eid`'s process is gone (restarted, or left `down`):
        the epoch it was evaluating goes to the next free evaluator."""
        self.evaluation.lost(eid, down)

    def for_supervisor(self) -> "ForSupervisor":
        return ForSupervisor(self)

    # ------------------------------------------------------------- messages
    def process_started(self, actor_id: int, incarnation: int) -> None:
        """The supervisor started a process under `actor_id` whose messages carry `incarnation`
        (a secret random number it handed the process): only that process keeps the id alive."""
        self.senders.started(actor_id, incarnation)

    def handle(self, msg: Message) -> None:
        """One decoded message: decode() checked every field's type and range (messages.SCHEMAS),
        so the meta is read as it is. Counters, budgets and liveness move only for a message that
        is accepted: from a process the supervisor started (for an id it runs), in sequence, and
        taken by its kind's handler (the learner token and the core's checks, for work)."""
        incarnation = msg.meta.get("incarnation", 0)
        refused = self.senders.admit(msg.actor_id, incarnation, msg.meta.get("seq", 0))
        if refused is not None:
            self._drop(refused, msg)
            return
        if is_evaluator(msg.actor_id):
            self.evaluation.seen(msg.actor_id, incarnation)
        if self._accept(msg) and self.senders.current(msg.actor_id, incarnation):
            # the supervisor's liveness: what the process it runs now sent, and what was taken
            self.senders.heard(msg.actor_id, time.monotonic(), work=msg.kind == self.algo.message_kind)

    def _accept(self, msg: Message) -> bool:
        """Hand `msg` to its kind's handler; True if it was taken, False if dropped."""
        if msg.kind == self.algo.message_kind:
            return self._on_work(msg)
        if msg.kind == "episode":
            self._on_episode(msg)
            return True
        if msg.kind == "eval":
            reason = self.evaluation.answer(msg)
            if reason is not None:
                self._drop(reason, msg)
            return reason is None
        if msg.kind == "heartbeat":
            return True
        self._drop("unexpected_kind", msg)
        return False

    def _on_work(self, msg: Message) -> bool:
        """Gradients or transitions. Their decisions count toward the step budget only once the core
        has taken them, so neither a dropped message nor a forged count moves the budget."""
        steps = msg.meta.get("steps", 0)
        if steps > self.max_message_steps:  # more decisions than one message of this algorithm holds
            self._drop("steps_out_of_range", msg)
            return False
        # on-policy work (a gradient) is only meaningful against the parameters of the learner
        # that published them; off-policy data (transitions) stays valid across a restart
        if self.algo.on_policy and msg.meta.get("learner") != self.incarnation:
            self._drop("other_learner", msg)
            return False
        reason = self.core.on_message(msg)
        if reason is not None:
            self._drop(reason, msg)
            return False
        self.steps += steps
        self.contributions[msg.actor_id] += 1
        return True

    def _drop(self, reason: str, msg: Message) -> None:
        self.drops.add(reason, 1, f"{msg.kind} from actor {msg.actor_id}")

    def _count_transport_drops(self) -> None:
        """What the transport refused (undecodable, over a cap, another run's: messages.decode) joins
        the learner's own drops by reason, so metrics.csv's train/dropped and the done event hold both."""
        self.drops.add_transport(getattr(self.transport, "dropped", {}))

    def _on_episode(self, msg: Message) -> None:
        self.episodes += 1
        ep = msg.meta
        self.actor_episodes[msg.actor_id] = max(self.actor_episodes.get(msg.actor_id, 0),
                                                ep.get("episode_index", 0) + 1)
        self.books.episode({"episodes": self.episodes, "steps": self.steps, "updates": self.core.updates,
                            "actor_id": msg.actor_id, "param_version": msg.param_version}, ep)
        every = self.cfg.train.eval_every_episodes
        if every and self.episodes // every > self.eval_epoch:
            self.eval_epoch = self.episodes // every
            self.request_eval(new_epoch=True)

    # ------------------------------------------------------------- loop
    @property
    def elapsed(self) -> float:
        return self.clock.elapsed

    def budget_reached(self) -> bool:
        return self.clock.reached(self.steps)

    def step(self, timeout_ms: int = 50, max_messages: int = 64) -> bool:
        """Receive, hand to the core, publish; then what is due of evaluation, checkpoints and the
        books. With nothing received and nothing learned, wait up to timeout_ms for a message. False once done."""
        got = self._receive(max_messages)
        updated = self.core.update()
        if not got and not updated and timeout_ms:
            self._receive(0, timeout_ms)
        self._count_transport_drops()
        self.publish()
        self.request_eval()
        if self.core.updates - self._last_ckpt_updates >= self.cfg.train.checkpoint_every:
            self.checkpoint()
        self._maybe_log()
        return not (self.stop_requested or self.budget_reached())

    def _receive(self, most: int, timeout_ms: int = 0) -> int:
        """Handle the messages waiting, up to `most` and the one after them (that showed there are
        more), or, with `most` 0, one message if it arrives within timeout_ms; returns how many of
        the first `most` came."""
        got = 0
        msg = self.transport.recv(timeout_ms if not most else 0)
        while msg is not None and got < most:
            self.handle(msg)
            got += 1
            msg = self.transport.recv(0)
        if msg is not None:
            self.handle(msg)
        return got

    def _maybe_log(self, force: bool = False) -> None:
        now = time.monotonic()
        if not (force or self.books.progress_due(now)):
            return
        self._count_transport_drops()  # also what arrived since the last step (finish() logs last)
        self.books.progress(now, Progress(
            self.elapsed, self.steps, self.episodes, self.core.updates, self.dropped, self.core.metrics(),
            self.eval_history[-1] if self.eval_history else None, self.clock.text(self.steps), self.evaluation.text()))

    # ------------------------------------------------------------- checkpoints
    def checkpoint(self, emergency: str = "") -> Path:
        """ckpt_<updates>.pt with everything a resume needs, including each CSV's row count (what
        --resume rolls the CSVs back to). emergency: the error this checkpoint was written after
        (_crashed); kept in the checkpoint and its event. A failed write raises CheckpointError."""
        state = {**self.core.state_dict(),
                 "counters": {"steps": self.steps, "episodes": self.episodes, "updates": self.core.updates,
                              "eval_epoch": self.eval_epoch, "elapsed_s": self.elapsed,
                              "actor_episodes": {str(k): v for k, v in self.actor_episodes.items()},
                              "contributions": {str(k): v for k, v in self.contributions.items()},
                              "seq_gaps": self.seq_gaps},
                 "run_id": self.run_id, "config": self.cfg.to_toml(), "eval_history": self.eval_history,
                 "torch_rng": torch.get_rng_state(), "rng": self._rng_states(), "tables": self.rundir.row_counts()}
        if emergency:
            state["emergency"] = emergency
        path = self.rundir.save_checkpoint(state, self.core.updates)
        self.books.event("checkpoint", updates=self.core.updates, steps=self.steps, file=path.name,
                          time_s=round(self.elapsed, 2), **({"emergency": emergency} if emergency else {}))
        self._last_ckpt_updates = self.core.updates
        return path

    def _restore(self, state: dict[str, Any]) -> tuple[float, list[dict]]:
        self.core.load_state_dict(state)
        c = state["counters"]
        self.steps, self.episodes, self.eval_epoch = int(c["steps"]), int(c["episodes"]), int(c["eval_epoch"])
        self.actor_episodes = {int(k): int(v) for k, v in c.get("actor_episodes", {}).items()}
        self.contributions = Counter({int(k): int(v) for k, v in c.get("contributions", {}).items()})
        if "torch_rng" in state:
            torch.set_rng_state(state["torch_rng"])
        if "rng" in state:
            self._set_rng_states(state["rng"])
        # the earlier segments' wall-clock, and the evaluation history
        return float(c.get("elapsed_s", 0.0)), list(state.get("eval_history", []))

    def _rng_states(self) -> dict[str, str]:
        """Every random stream the learner draws from, as JSON text (a weights_only checkpoint holds
        strings, not numpy arrays or pickled objects). torch's state is stored beside it as a tensor."""
        py = random.getstate()
        name, keys, pos, has_gauss, cached = np.random.get_state()
        return {"python": json.dumps([py[0], list(py[1]), py[2]]),
                "numpy": json.dumps([name, keys.tolist(), int(pos), int(has_gauss), float(cached)]),
                **self.core.rng_states()}

    def _set_rng_states(self, states: dict[str, str]) -> None:
        if "python" in states:
            v, internal, gauss = json.loads(states["python"])
            random.setstate((v, tuple(internal), gauss))
        if "numpy" in states:
            name, keys, pos, has_gauss, cached = json.loads(states["numpy"])
            np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
        self.core.set_rng_states(states)

    @contextlib.contextmanager
    def finishing(self) -> Iterator[None]:
        """Wrap the training loop: finish() after it, on a stop signal (request_stop) and on Ctrl-C
        too, so nothing learned is lost; an unexpected error gets an emergency checkpoint and a
        `failed` event (_crashed), then goes on up (the launcher exits non-zero)."""
        try:
            yield
        except KeyboardInterrupt:
            self.books.log("interrupted: writing a final checkpoint")
            self.finish(why="interrupted")
            raise
        except Exception as e:
            self._crashed(e)
            raise
        self.finish()

    def request_stop(self, signal_name: str) -> None:
        """Stop after the current step (what wiring's SIGTERM / SIGINT handler calls): the loop
        ends between two steps, never inside an update, so finish() checkpoints a consistent state.
        Only flags: a signal handler must not write files or the terminal."""
        self.stopped_by = self.stopped_by or signal_name
        self.stop_requested = True

    def fail(self, reason: str) -> None:
        """The run cannot make progress: say why (log, events); the launcher exits non-zero."""
        self.failure = reason
        self.books.log(f"FAILED: {reason}")
        self.books.event("failed", why=reason, time_s=round(self.elapsed, 2))

    def _crashed(self, e: BaseException) -> None:
        """An error ended the training loop. Write an emergency checkpoint if the state is
        consistent: the error did not come from a checkpoint write (CheckpointError: the disk, not the
        state, is the problem) and every parameter is finite. Then the `failed` event with the reason,
        and the stop broadcast. Each step is best-effort (on a full disk the log may not take a line):
        the caller re-raises the original error."""
        reason = one_line(e)
        saved, why_not = None, ""
        if isinstance(e, CheckpointError):
            why_not = "the error was a checkpoint write"
        elif not all(bool(torch.isfinite(p).all()) for p in self.core.model.parameters()):
            why_not = "the parameters are not finite"
        else:
            try:
                saved = self.checkpoint(emergency=reason).name
            except Exception as e2:  # noqa: BLE001 - the original error is what goes on up
                why_not = f"it could not be written ({one_line(e2)})"
        self.failure = self.failure or f"the learner stopped on an error: {reason}"
        note = f"emergency checkpoint {saved}" if saved else f"no emergency checkpoint: {why_not}"
        with contextlib.suppress(Exception):
            self.books.log(f"FAILED: {reason}; {note}")
        with contextlib.suppress(Exception):
            self.books.event("failed", why=self.failure, error=reason, emergency_checkpoint=saved,
                              time_s=round(self.elapsed, 2))
        with contextlib.suppress(Exception):
            for _ in range(3):
                self.publish(stop=True)

    def finish(self, why: str | None = None) -> None:
        """Final checkpoint and a stop broadcast (actors exit when they see it); the `done` event
        says why the run ended: budget, signal (which one), interrupted, failed, or stopped."""
        why = why or ("failed" if self.failure else "signal" if self.stopped_by else
                      "budget" if self.budget_reached() else "stopped")
        if self.stopped_by:
            word = "interrupted" if self.stopped_by == "SIGINT" else "terminated"
            self.books.log(f"{word}: writing a final checkpoint ({self.stopped_by})")
        self._maybe_log(force=True)
        try:
            self.checkpoint()
        except CheckpointError as e:
            self._crashed(e)
            raise
        for _ in range(3):  # PUB/SUB may drop one message; actors that miss all three time out on their own
            self.publish(stop=True)
            time.sleep(0.05)
        self.books.event("done", why=why, **({"signal": self.stopped_by} if self.stopped_by else {}),
                          steps=self.steps, episodes=self.episodes, updates=self.core.updates,
                          seconds=round(self.elapsed, 2), dropped=dict(self.dropped), seq_gaps=self.seq_gaps,
                          eval_unanswered=self.evaluation.unanswered(), time_s=round(self.elapsed, 2))
        self.books.log(f"done: {self.steps} steps, {self.episodes} episodes, {self.core.updates} updates in "
                       f"{self.elapsed:.1f} s; dropped {dict(self.dropped) or 'none'}; "
                       f"messages missing in sequence {self.seq_gaps}")
        self.rundir.close_sinks()


class ForSupervisor:
    """What the Supervisor (wiring.py) reads of a learner and tells it, and nothing more: the
    processes it starts, when each was last heard and last sent work, the evaluators and their
    losses, where an actor's episodes go on, and whether anyone has made a decision yet."""

    def __init__(self, learner: Learner):
        self._learner = learner

    @property
    def evaluator_ids(self) -> list[int]:
        return self._learner.evaluation.pool.ids

    def first_episode(self, actor_id: int) -> int:
        """The episode a (re)started actor begins with: its episodes so far (its seed stream goes on)."""
        return self._learner.actor_episodes.get(actor_id, 0)

    def started(self, actor_id: int, incarnation: int) -> None:
        self._learner.process_started(actor_id, incarnation)

    def last_heard(self, actor_id: int, since: float) -> float:
        return self._learner.senders.last_heard(actor_id, since)

    def worked_since(self, actor_id: int, since: float) -> bool:
        return self._learner.senders.worked_since(actor_id, since)

    def evaluator_lost(self, eid: int, down: bool = False) -> None:
        self._learner.evaluator_lost(eid, down)

    def decided(self) -> bool:
        """Has any actor's decision been taken (counted in the step budget) yet?"""
        return self._learner.steps > 0

    def time_s(self) -> float:
        return round(self._learner.elapsed, 2)
