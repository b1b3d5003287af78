"""The learner: applies what actors send, publishes parameters, keeps the run's books.

`Learner` is the shell (messages, duplicates and gaps, counters, budgets, evaluation schedule,
metrics, checkpoints, learner incarnations); the algorithm is a `LearnerCore` (algos/core.py)
built from the `ALGOS` entry, whose `message_kind` and `on_policy` tell the shell what to pass it
and what to drop across a learner restart.
"""
from __future__ import annotations

import contextlib
import json
import random
import time
import uuid
from collections import Counter, deque
from typing import Any, Iterator

import numpy as np
import torch

from .algos.core import Algo, LearnerCore
from .config import Config, ConfigError
from .models import state_to_arrays
from .rundir import RunDir
from .transport import Message
from .transport.messages import LearnerTransport


# metrics.csv has the same columns from its first row on (a CSV cannot grow columns later)
TRAIN_EPISODE_METRICS = ("train/mean_reward", "train/mean_waiting_time", "train/mean_queue", "train/mean_delay")
EVAL_METRICS = ("eval/epoch", "eval/mean_waiting_time", "eval/mean_queue", "eval/mean_reward", "eval/mean_delay")
# an episode's figures the learner averages (logs, metrics.csv, eval history); mean_delay is the
# network-wide one (docs/design.md); episodes reported by older actors may lack it
SUMMARY = ("mean_waiting_time", "mean_queue", "mean_reward", "mean_delay")
HIGHER_IS_BETTER = ("mean_reward",)


def _minutes(seconds: float) -> str:
    return f"{seconds / 60.0:.0f} min" if seconds >= 90 else f"{seconds:.0f} s"


def _mean_of(rows: list[dict], key: str) -> float | str:
    values = [float(r[key]) for r in rows if key in r and r[key] != ""]
    return float(np.mean(values)) if values else ""


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("train.device = 'cuda' but torch sees no CUDA device; use 'auto' or 'cpu'")
    return torch.device(name)


class Learner:
    """Shell: receive, apply, publish, evaluate-on-schedule, log, checkpoint, stop at the budget."""

    PUBLISH_EVERY_SECONDS = 1.0  # also re-publish on a timer so late or restarted actors get parameters
    KEEP_EVAL_PARAMS = 4  # epochs whose parameters stay in memory until their evaluation answers
    EVAL_REPEAT_SECONDS = 3.0  # re-send an unanswered evaluation request (PUB/SUB may drop; a restarted evaluator)

    def __init__(self, cfg: Config, algo: Algo, core: LearnerCore, transport: LearnerTransport, rundir: RunDir,
                 run_id: str, resume: dict[str, Any] | None = None, echo: bool = True):
        self.cfg, self.algo, self.core, self.transport, self.rundir, self.run_id = cfg, algo, core, transport, rundir, run_id
        self.echo = echo
        self.hash = cfg.fingerprint()
        self.steps = 0
        self.episodes = 0
        self.eval_epoch = 0
        self.actor_episodes: dict[int, int] = {}
        self.eval_history: list[dict] = []
        self.elapsed_before = 0.0  # wall-clock seconds of earlier segments of a resumed run
        self.contributions: Counter[int] = Counter()  # actor id -> messages applied, over the whole run
        # A fresh token per learner process, sent with the parameters and echoed by actors in their
        # messages: after a restart (--resume) the update counter goes back to the checkpoint, so a
        # gradient an actor computed against the dead learner's parameters can carry a version the
        # new learner also reaches. The token tells them apart; such gradients are dropped.
        self.incarnation = uuid.uuid4().hex[:12]
        if resume is not None:
            self._restore(resume)
        if cfg.train.writes_tensorboard:
            from .tools.tensorboard import TensorBoardSink
            rundir.sinks.append(TensorBoardSink(rundir.path))
        self.t0 = time.monotonic()
        t = cfg.train
        self._budget_start = max((self.elapsed_before / (60.0 * t.max_minutes)) if t.max_minutes else 0.0,
                                 (self.steps / t.max_steps) if t.max_steps else 0.0)
        self.last_seen: dict[int, float] = {}
        self.last_work: dict[int, float] = {}  # actor id -> when its last gradients/transitions arrived
        self.failure: str | None = None  # set by fail(): the run ended because it could not make progress
        self.dropped: Counter[str] = Counter()
        self._last_seq: dict[int, tuple[int, int]] = {}
        self.seq_gaps = int(resume["counters"].get("seq_gaps", 0)) if resume else 0  # see handle()
        self.recent: deque[dict] = deque(maxlen=20)
        self._published_version = -1
        self._published_at = 0.0
        # the evaluation request of the newest epoch: parameters as they were when it ended
        self._eval_request: Message | None = None
        self._last_eval_echo = -float("inf")
        self._eval_params: dict[int, Message] = {}  # epoch -> the parameters sent for it (best.pt)
        self.best = self.rundir.read_best()  # {"epoch", "metric", "value", ...} of checkpoints/best.pt
        self._eval_requested_at = 0.0
        self.eval_answered = max((int(h.get("epoch") or 0) for h in self.eval_history), default=0)
        self._last_log = time.monotonic()
        self._log_mark = (self.steps, self.core.updates, time.monotonic())
        self._last_ckpt_updates = self.core.updates
        self.stop_requested = False

    # ------------------------------------------------------------- parameters
    def publish(self, force: bool = False, stop: bool = False) -> None:
        now = time.monotonic()
        due = self.core.updates - self._published_version >= self.cfg.train.publish_every
        if not (force or stop or due or now - self._published_at >= self.PUBLISH_EVERY_SECONDS):
            return
        msg = self._params_message(stop)
        self.transport.publish(msg, channel="actors")
        if stop:  # the evaluator listens on its own channel
            self.transport.publish(msg, channel="evaluator")
        self._published_version, self._published_at = self.core.updates, now

    def _params_message(self, stop: bool) -> Message:
        """The current parameters (a fresh copy) with the run's counters, as actors and the evaluator read them."""
        meta = {"steps": self.steps, "episodes": self.episodes, "eval_epoch": self.eval_epoch,
                "elapsed_s": round(self.elapsed, 2), "stop": stop, "config_hash": self.hash,
                "learner": self.incarnation}
        return Message("params", self.run_id, 0, self.core.updates, meta=meta, arrays=state_to_arrays(self.core.model))

    def request_eval(self, new_epoch: bool = False) -> None:
        """Send the evaluator the parameters of the epoch that just ended (new_epoch), or send the
        pending request again if no result for it has come back within EVAL_REPEAT_SECONDS. The
        evaluator takes the newest request it holds, so when it falls behind it skips epochs."""
        now = time.monotonic()
        if new_epoch:
            self._eval_request = self._params_message(stop=False)
            self._eval_params[self.eval_epoch] = self._eval_request
            for old in sorted(self._eval_params)[:-self.KEEP_EVAL_PARAMS]:
                del self._eval_params[old]
        elif (self._eval_request is None or self.eval_answered >= self.eval_epoch
              or now - self._eval_requested_at < self.EVAL_REPEAT_SECONDS):
            return
        self.transport.publish(self._eval_request, channel="evaluator")
        self._eval_requested_at = now

    # ------------------------------------------------------------- messages
    def handle(self, msg: Message) -> None:
        self.last_seen[msg.actor_id] = time.monotonic()
        seq = (int(msg.meta.get("incarnation", 0)), int(msg.meta.get("seq", 0)))
        prev = self._last_seq.get(msg.actor_id)
        if prev is not None and seq[0] == prev[0]:
            if seq[1] <= prev[1]:
                self._drop("duplicate", msg)
                return
            # one actor process, one ordered TCP stream: a skipped number is a message lost in
            # transit (or dropped undecodable by the transport), which should never happen
            self.seq_gaps += seq[1] - prev[1] - 1
        self._last_seq[msg.actor_id] = seq
        if msg.kind == self.algo.message_kind:
            self.last_work[msg.actor_id] = self.last_seen[msg.actor_id]
            self.steps += int(msg.meta.get("steps", 0))
            # on-policy work (a gradient) is only meaningful against the parameters of the learner
            # that published them; off-policy data (transitions) stays valid across a restart
            if self.algo.on_policy and msg.meta.get("learner") != self.incarnation:
                self._drop("other_learner", msg)
                return
            reason = self.core.on_message(msg)
            if reason is None:
                self.contributions[msg.actor_id] += 1
            else:
                self._drop(reason, msg)
        elif msg.kind == "episode":
            self._on_episode(msg)
        elif msg.kind == "eval":
            self._on_eval(msg)
        elif msg.kind != "heartbeat":
            self._drop("unexpected_kind", msg)

    def _drop(self, reason: str, msg: Message) -> None:
        self.dropped[reason] += 1
        if self.dropped[reason] in (1, 10, 100, 1000) or self.dropped[reason] % 10000 == 0:
            self.rundir.log(f"dropped {msg.kind} from actor {msg.actor_id}: {reason} "
                            f"(x{self.dropped[reason]} so far)", echo=self.echo)

    def _on_episode(self, msg: Message) -> None:
        self.episodes += 1
        ep = dict(msg.meta)
        self.actor_episodes[msg.actor_id] = max(self.actor_episodes.get(msg.actor_id, 0),
                                                int(ep.get("episode_index", 0)) + 1)
        self.recent.append(ep)
        row = {"episodes": self.episodes, "steps": self.steps, "updates": self.core.updates,
               "actor_id": msg.actor_id, "param_version": msg.param_version}
        row.update({k: ep.get(k, "") for k in ("seed", "mean_queue", "mean_waiting_time", "mean_time_loss",
                                               "vehicles_finished", "mean_reward", "teleports", "sim_error",
                                               "mean_delay", "vehicles_pending")})
        self.rundir.append_row("episodes", row)
        every = self.cfg.train.eval_every_episodes
        if every and self.episodes // every > self.eval_epoch:
            self.eval_epoch = self.episodes // every
            self.request_eval(new_epoch=True)

    def _on_eval(self, msg: Message) -> None:
        rows = msg.meta.get("rows", [])
        time_s = round(self.elapsed, 2)
        for r in rows:  # time_s: the run's wall-clock when these parameters were published (learning speed)
            time_s = r.pop("params_elapsed_s", round(self.elapsed, 2))
            self.rundir.append_row("eval", {"time_s": time_s,
                                            "eval_seconds": round(float(msg.meta.get("seconds", 0.0)), 2), **r})
        self.eval_answered = max(self.eval_answered, int(msg.meta.get("epoch") or 0))
        if rows:
            summary = {"epoch": msg.meta.get("epoch"), "param_version": msg.param_version,
                       **{k: _mean_of(rows, k) for k in SUMMARY}}
            self.eval_history.append(summary)
            self.rundir.event("eval", **summary, episodes=len(rows), time_s=time_s)
            new_best = self._keep_if_best(summary, len(rows))
            delay = f", delay {summary['mean_delay']:.2f} s" if summary["mean_delay"] != "" else ""
            self.rundir.log(f"eval epoch {summary['epoch']} (params v{msg.param_version}): waiting "
                            f"{summary['mean_waiting_time']:.2f} s, queue {summary['mean_queue']:.2f}{delay}, "
                            f"reward {summary['mean_reward']:.3f}{' (best so far: checkpoints/best.pt)' if new_best else ''}",
                            echo=self.echo and self._eval_echo_due())

    def _eval_echo_due(self) -> bool:
        """At most one evaluation line per log interval on the terminal (log.txt has every one; the
        progress line carries the last and the best)."""
        now = time.monotonic()
        if now - self._last_eval_echo < self.cfg.train.log_every_seconds:
            return False
        self._last_eval_echo = now
        return True

    def _keep_if_best(self, summary: dict[str, Any], n_episodes: int) -> bool:
        """Save the evaluated parameters as checkpoints/best.pt when their train.best_metric beats
        every earlier epoch's. These are the parameters the evaluator ran, not the learner's newer
        ones, so best.pt is the policy that scored. It was chosen on the evaluation seeds: judge it
        on others (evaluate's default seeds start past them)."""
        metric = self.cfg.train.best_metric
        value = summary.get(metric, "")
        sent = self._eval_params.get(int(summary.get("epoch") or 0))
        if value == "" or sent is None:
            return False
        if self.best.get("metric") == metric:
            best = self.best["value"]
            if not ((value > best) if metric in HIGHER_IS_BETTER else (value < best)):
                return False
        model = {k: torch.from_numpy(np.array(v, copy=True)) for k, v in sent.arrays.items()}
        self.best = {"epoch": int(summary["epoch"]), "metric": metric, "value": float(value),
                     "episodes": n_episodes, "param_version": sent.param_version,
                     "steps": int(sent.meta.get("steps", 0)), "time_s": float(sent.meta.get("elapsed_s", 0.0))}
        self.rundir.save_best({"model": model, "config": self.cfg.to_toml(), "run_id": self.run_id, "best": self.best,
                               "counters": {"steps": self.best["steps"], "episodes": int(sent.meta.get("episodes", 0)),
                                            "updates": sent.param_version, "eval_epoch": self.best["epoch"]}})
        self.rundir.event("best", **self.best)
        return True

    # ------------------------------------------------------------- loop
    @property
    def elapsed(self) -> float:
        return self.elapsed_before + time.monotonic() - self.t0

    def budget_reached(self) -> bool:
        t = self.cfg.train
        if t.max_steps and self.steps >= t.max_steps:
            return True
        return bool(t.max_minutes and self.elapsed >= 60.0 * t.max_minutes)

    def step(self, timeout_ms: int = 50, max_messages: int = 64) -> bool:
        """Drain messages, update once if the core can, publish, log, checkpoint. False once done."""
        got = 0
        msg = self.transport.recv(0)
        while msg is not None and got < max_messages:
            self.handle(msg)
            got += 1
            msg = self.transport.recv(0)
        if msg is not None:
            self.handle(msg)
        updated = self.core.update()
        if not got and not updated and timeout_ms:
            msg = self.transport.recv(timeout_ms)
            if msg is not None:
                self.handle(msg)
        self.publish()
        self.request_eval()
        if self.core.updates - self._last_ckpt_updates >= self.cfg.train.checkpoint_every:
            self.checkpoint()
        self._maybe_log()
        return not (self.stop_requested or self.budget_reached())

    def _budget_text(self) -> str:
        """' | 43% of 30 min, ~17 min left': the share of the budget that will run out first."""
        t, shares = self.cfg.train, []
        if t.max_minutes:
            shares.append((self.elapsed / (60.0 * t.max_minutes), f"{t.max_minutes:g} min"))
        if t.max_steps:
            shares.append((self.steps / t.max_steps, f"{t.max_steps} steps"))
        if not shares:
            return ""
        share, of = max(shares)
        spent = self.elapsed - self.elapsed_before
        started = min(self._budget_start, share)  # a resumed run: what was left when this segment began
        eta = spent * (1.0 - share) / (share - started) if share > started + 1e-6 else None
        left = "" if eta is None or share >= 1 else f", ~{_minutes(eta)} left"
        return f" | {100.0 * min(share, 1.0):.0f}% of {of}{left}"

    def _eval_text(self) -> str:
        if not self.eval_history:
            return "no evaluation yet"
        last, metric = self.eval_history[-1], self.cfg.train.best_metric
        name = metric.removeprefix("mean_").replace("_", " ")
        if last.get(metric, "") == "":
            return f"last eval waiting {last['mean_waiting_time']:.2f} s (epoch {last['epoch']})"
        unit = {"mean_delay": " s", "mean_waiting_time": " s"}.get(metric, "")
        best = (f"; best {self.best['value']:.2f}{unit} at epoch {self.best['epoch']}"
                if self.best.get("metric") == metric else "")
        return f"eval {name} {last[metric]:.2f}{unit} (epoch {last['epoch']}{best})"

    def _maybe_log(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_log < self.cfg.train.log_every_seconds:
            return
        steps0, upd0, t0 = self._log_mark
        dt = max(now - t0, 1e-9)
        row = {"time_s": round(self.elapsed, 2), "train/steps": self.steps, "train/episodes": self.episodes,
               "train/updates": self.core.updates, "perf/steps_per_s": (self.steps - steps0) / dt,
               "perf/updates_per_s": (self.core.updates - upd0) / dt,
               "train/dropped": sum(self.dropped.values()), "train/dropped_stale": self.dropped.get("stale", 0)}
        row.update({k: "" for k in (*TRAIN_EPISODE_METRICS, *self.core.metric_names, *EVAL_METRICS)})
        if self.recent:
            for k in SUMMARY:
                row[f"train/{k}"] = _mean_of(list(self.recent), k)
        row.update(self.core.metrics())
        if self.eval_history:
            last = self.eval_history[-1]
            row["eval/epoch"] = last["epoch"]
            for k in SUMMARY:
                row[f"eval/{k}"] = last.get(k, "")
        self.rundir.append_row("metrics", row)
        self.rundir.log(f"steps {self.steps} ({row['perf/steps_per_s']:.1f}/s) | episodes {self.episodes} | "
                        f"updates {self.core.updates} ({row['perf/updates_per_s']:.1f}/s){self._budget_text()} | "
                        f"{self._eval_text()}", echo=self.echo)
        self._last_log = now
        self._log_mark = (self.steps, self.core.updates, now)

    # ------------------------------------------------------------- checkpoints
    def checkpoint(self) -> None:
        state = {**self.core.state_dict(),
                 "counters": {"steps": self.steps, "episodes": self.episodes, "updates": self.core.updates,
                              "eval_epoch": self.eval_epoch, "elapsed_s": self.elapsed,
                              "actor_episodes": {str(k): v for k, v in self.actor_episodes.items()},
                              "contributions": {str(k): v for k, v in self.contributions.items()},
                              "seq_gaps": self.seq_gaps},
                 "run_id": self.run_id, "config": self.cfg.to_toml(), "eval_history": self.eval_history,
                 "torch_rng": torch.get_rng_state(), "rng": self._rng_states()}
        path = self.rundir.save_checkpoint(state, self.core.updates)
        self.rundir.event("checkpoint", updates=self.core.updates, steps=self.steps, file=path.name,
                          time_s=round(self.elapsed, 2))
        self._last_ckpt_updates = self.core.updates

    def _restore(self, state: dict[str, Any]) -> None:
        self.core.load_state_dict(state)
        c = state["counters"]
        self.steps, self.episodes, self.eval_epoch = int(c["steps"]), int(c["episodes"]), int(c["eval_epoch"])
        self.elapsed_before = float(c.get("elapsed_s", 0.0))
        self.actor_episodes = {int(k): int(v) for k, v in c.get("actor_episodes", {}).items()}
        self.eval_history = list(state.get("eval_history", []))
        self.contributions = Counter({int(k): int(v) for k, v in c.get("contributions", {}).items()})
        if "torch_rng" in state:
            torch.set_rng_state(state["torch_rng"])
        if "rng" in state:
            self._set_rng_states(state["rng"])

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
        """Wrap the training loop: finish() after it, and on Ctrl-C too, so nothing learned is lost."""
        try:
            yield
        except KeyboardInterrupt:
            self.rundir.log("interrupted: writing a final checkpoint", echo=self.echo)
            self.finish()
            raise
        self.finish()

    def fail(self, reason: str) -> None:
        """The run cannot make progress: say why (log, events); the launcher exits non-zero."""
        self.failure = reason
        self.rundir.log(f"FAILED: {reason}", echo=self.echo)
        self.rundir.event("failed", why=reason, time_s=round(self.elapsed, 2))

    def finish(self) -> None:
        """Final checkpoint and a stop broadcast (actors exit when they see it)."""
        self._maybe_log(force=True)
        self.checkpoint()
        for _ in range(3):  # PUB/SUB may drop one message; actors that miss all three time out on their own
            self.publish(stop=True)
            time.sleep(0.05)
        self.rundir.event("done", steps=self.steps, episodes=self.episodes, updates=self.core.updates,
                          seconds=round(self.elapsed, 2), dropped=dict(self.dropped), seq_gaps=self.seq_gaps,
                          time_s=round(self.elapsed, 2))
        self.rundir.log(f"done: {self.steps} steps, {self.episodes} episodes, {self.core.updates} updates in "
                        f"{self.elapsed:.1f} s; dropped {dict(self.dropped) or 'none'}; "
                        f"messages missing in sequence {self.seq_gaps}", echo=self.echo)
        self.rundir.close_sinks()
