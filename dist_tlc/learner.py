"""The learner: applies what actors send, publishes parameters, keeps the run's books.

`Learner` is the shell: it receives, hands work to the core, publishes, keeps the run's counters
and checkpoints them, and stops at the budget or on a signal. Its parts, each alone:
`liveness.Senders` (who may speak, in order: duplicates, sequence gaps, liveness for the
supervisor), `publishing.Publisher` (when parameters go out; float16 on the wire where that loses
nothing; which work may come back), `checkpoints.Checkpoints` (ckpt_<updates>.pt with every random
stream; the emergency checkpoint), `eval_schedule.EvalSchedule` (which epochs are evaluated by whom,
the history, checkpoints/best.pt), `books.Books` (CSV rows, log lines, events, the progress line;
`books.Clock`: the budgets), `run_end.RunEnd` (signals, failures, the done event) and
`for_supervisor.ForSupervisor` (what the supervisor reads of it). The algorithm is a `LearnerCore`
(algos/core.py) built from the `ALGOS` entry, whose `message_kind` and `on_policy` tell the shell
what to pass it and what to drop across a learner restart.
"""
from __future__ import annotations

import contextlib
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Any, Iterator

import torch

from .algos.core import Algo, LearnerCore
from .books import Books, Clock, Drops, Progress
from .checkpoints import Checkpoints, emergency_checkpoint, set_random_streams
from .config import Config, ConfigError
from .eval_schedule import EvalPool, EvalSchedule
from .events import is_evaluator
from .for_supervisor import ForSupervisor
from .liveness import Senders
from .models import state_to_arrays
from .publishing import Publisher, work_refusal
from .rundir import CheckpointError, RestoreError, RunDir, one_line
from .run_end import RunEnd
from .transport import Message
from .transport.messages import LearnerTransport

# EvalPool and ForSupervisor: their homes are eval_schedule.py and for_supervisor.py
__all__ = ["EvalPool", "ForSupervisor", "Learner", "resolve_device"]


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("train.device = 'cuda' but torch sees no CUDA device; use 'auto' or 'cpu'")
    return torch.device(name)


def _part(path: str, doc: str | None = None) -> property:
    """A part's attribute `part.name`, read-only under the learner's own name."""
    part, name = path.split(".")
    return property(lambda self: getattr(getattr(self, part), name), doc=doc)


class Learner:
    """Shell: receive, apply, publish, evaluate-on-schedule, log, checkpoint, stop at the budget."""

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
        # the checkpoint's imitation anchor (warmstart.KeepImitating), which wiring re-installs on a resume
        self.restored_anchor: dict[str, Any] | None = resume.get("keep_imitating") if resume is not None else None
        if resume is not None:
            try:
                elapsed_before, restored_history = self._restore(resume)
            except Exception as e:  # noqa: BLE001 - whatever does not fit: --resume tries the previous checkpoint
                raise RestoreError(one_line(e)) from e
        if cfg.train.writes_tensorboard:
            from .tensorboard import TensorBoardSink
            rundir.sinks.append(TensorBoardSink(rundir.path))
        self.clock = Clock(cfg.train, elapsed_before, self.steps)
        # who sends, in order (duplicates, gaps), the processes the supervisor started, and liveness;
        # the same dicts under the names tests and tools read
        self.senders = Senders(int(resume["counters"].get("seq_gaps", 0)) if resume else 0)
        self.last_seen, self.last_work = self.senders.last_seen, self.senders.last_work
        self.processes, self._last_seq = self.senders.processes, self.senders.last_seq
        self.max_message_steps = algo.decisions_per_message(cfg)  # what one message can spend of the budget
        self.publisher = Publisher(lambda msg, channel: self.transport.publish(msg, channel=channel),
                                   cfg.train.publish_every, cfg.transport.param_dtype)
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
        self.checkpoints = Checkpoints(rundir, self.books, self.clock, core, cfg.train.checkpoint_every)
        self.end = RunEnd(self.books, self.clock)  # how the run ends: signals, failures, the done event
        # what wiring ran this learner with, for tests and post-mortems: run_debug's actor, run_distributed's
        # Supervisor (both are built after the learner, from what it restored)
        self.debug_actor: Any = None
        self.supervisor: Any = None

    # the parts' state under the learner's names, as wiring, the launcher, tests and tools read it
    stop_requested, stopped_by, failure = _part("end.stop_requested"), _part("end.stopped_by"), _part("end.failure")
    seq_gaps = _part("senders.seq_gaps", "Messages missing from a sender's sequence, over the whole run.")
    evals, eval_history = _part("evaluation.pool"), _part("evaluation.history")
    best, eval_skipped = _part("evaluation.best"), _part("evaluation.skipped")
    elapsed = _part("clock.elapsed", "The run's wall-clock seconds, earlier segments included (books.Clock).")

    # ------------------------------------------------------------- parameters
    def publish(self, force: bool = False, stop: bool = False) -> None:
        """The parameters to the actors when due (publishing.Publisher); `stop`: the stop broadcast, to
        every evaluator too."""
        self.publisher.publish(self.core.updates, lambda: self._params_message(stop), self.evaluation.channels,
                               force, stop)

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
            elif self.evaluation.worse_by is not None and hasattr(self.core, "on_evaluation"):
                self.core.on_evaluation(self.evaluation.worse_by)  # warm_start.keep_rearm (warmstart.KeepImitating)
            return reason is None
        if msg.kind == "heartbeat":
            return True
        self._drop("unexpected_kind", msg)
        return False

    def _on_work(self, msg: Message) -> bool:
        """Gradients or transitions. Their decisions count toward the step budget only once the core
        has taken them, so neither a dropped message nor a forged count moves the budget."""
        steps = msg.meta.get("steps", 0)
        reason = work_refusal(msg, self.max_message_steps, self.algo.on_policy, self.incarnation)  # publishing.py
        if reason is None:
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
        if self.checkpoints.due():
            self.checkpoint()
        self._maybe_log()
        return not (self.stop_requested or self.budget_reached())

    def await_evaluations(self, seconds: float) -> None:
        """At the budget: up to `seconds` for the answers of the evaluations running now (train.
        final_eval_wait_seconds). Work arriving meanwhile is past the budget: read and not applied."""
        waiting, deadline = self.evaluation.in_flight(), time.monotonic() + seconds
        while waiting & self.evaluation.in_flight() and time.monotonic() < deadline and not self.stop_requested:
            self.evaluation.send_due(time.monotonic())  # a request sent before its evaluator listened goes again
            msg = self.transport.recv(50)
            if msg is not None and is_evaluator(msg.actor_id):
                self.handle(msg)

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
        """ckpt_<updates>.pt with everything a resume needs (checkpoints.Checkpoints). emergency: the
        error this checkpoint was written after (_crashed). A failed write raises CheckpointError."""
        counters = {"steps": self.steps, "episodes": self.episodes, "updates": self.core.updates,
                    "eval_epoch": self.eval_epoch, "elapsed_s": self.elapsed,
                    "actor_episodes": {str(k): v for k, v in self.actor_episodes.items()},
                    "contributions": {str(k): v for k, v in self.contributions.items()}, "seq_gaps": self.seq_gaps}
        return self.checkpoints.save(counters, {"run_id": self.run_id, "config": self.cfg.to_toml(),
                                                "eval_history": self.eval_history}, self.steps, emergency)

    def _restore(self, state: dict[str, Any]) -> tuple[float, list[dict]]:
        self.core.load_state_dict(state)
        c = state["counters"]
        self.steps, self.episodes, self.eval_epoch = int(c["steps"]), int(c["episodes"]), int(c["eval_epoch"])
        self.actor_episodes = {int(k): int(v) for k, v in c.get("actor_episodes", {}).items()}
        self.contributions = Counter({int(k): int(v) for k, v in c.get("contributions", {}).items()})
        set_random_streams(state, self.core)  # checkpoints.py
        # the earlier segments' wall-clock, and the evaluation history
        return float(c.get("elapsed_s", 0.0)), list(state.get("eval_history", []))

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
        self.end.request_stop(signal_name)

    def fail(self, reason: str) -> None:
        """The run cannot make progress: say why (log, events); the launcher exits non-zero."""
        self.end.fail(reason)

    def _crashed(self, e: BaseException) -> None:
        """An error ended the training loop. Write an emergency checkpoint if the state is
        consistent: the error did not come from a checkpoint write (CheckpointError: the disk, not the
        state, is the problem) and every parameter is finite. Then the `failed` event with the reason,
        and the stop broadcast. Each step is best-effort (on a full disk the log may not take a line):
        the caller re-raises the original error."""
        reason = one_line(e)
        saved, why_not = emergency_checkpoint(e, self.core.model.parameters(),
                                              lambda why: self.checkpoint(emergency=why))  # checkpoints.py
        self.end.crashed(reason, saved, why_not)  # the failed log line and event
        with contextlib.suppress(Exception):
            for _ in range(3):
                self.publish(stop=True)

    def finish(self, why: str | None = None) -> None:
        """Final checkpoint and a stop broadcast (actors exit when they see it); the `done` event
        says why the run ended: budget, signal (which one), interrupted, failed, or stopped."""
        why = why or self.end.why(self.budget_reached())
        self.end.stopping()
        self._maybe_log(force=True)
        try:
            self.checkpoint()
        except CheckpointError as e:
            self._crashed(e)
            raise
        for _ in range(3):  # PUB/SUB may drop one message; actors that miss all three time out on their own
            self.publish(stop=True)
            time.sleep(0.05)
        self.end.done(why, self.steps, self.episodes, self.core.updates, self.dropped, self.seq_gaps,
                      self.evaluation.unanswered())
        self.rundir.close_sinks()
