"""The learner: applies what actors send, publishes parameters, keeps the run's books.

`Learner` is the shell (messages, counters, budgets, evaluation schedule, metrics, checkpoints);
the algorithm is a core with `on_message(msg) -> reason | None`, `update() -> bool`,
`state_dict()` / `load_state_dict()`:
- `A3CLearnerCore`: applies each actor gradient with Adam as it arrives (bounded staleness).
- `ApexLearnerCore`: prioritized replay fed by actor transitions; samples, updates, writes back
  priorities, syncs the target network.
"""
from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import random
import time
import uuid
from collections import Counter, deque
from typing import Any, Iterator

import numpy as np
import torch
from torch import nn

from .algos.a3c import clip_grad_norm
from .algos.dqn import dqn_loss, td_targets
from .config import Config, ConfigError
from .models import assign_grads, state_to_arrays
from .replay import PrioritizedReplay
from .rundir import RunDir
from .transport import Message


# metrics.csv has the same columns from its first row on (a CSV cannot grow columns later)
TRAIN_EPISODE_METRICS = ("train/mean_reward", "train/mean_waiting_time", "train/mean_queue")
EVAL_METRICS = ("eval/epoch", "eval/mean_waiting_time", "eval/mean_queue", "eval/mean_reward")


def config_hash(cfg: Config) -> str:
    """Fingerprint of what actors and learner must agree on (scenario, env, model, algorithm)."""
    text = "".join(line for line in cfg.to_toml().splitlines(True)
                   if not line.startswith("#"))
    keep = [s for s in text.split("\n[") if s.split("]")[0] in ("scenario", "env", "model", "a3c", "apex")]
    return hashlib.sha256(("|".join(keep) + cfg.train.algo).encode()).hexdigest()[:16]


def make_adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel where torch has one for the device (4x faster step on CPU here)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr)


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("train.device = 'cuda' but torch sees no CUDA device; use 'auto' or 'cpu'")
    return torch.device(name)


class A3CLearnerCore:
    kind = "gradients"
    metric_names = ("loss/policy_loss", "loss/value_loss", "loss/entropy", "loss/grad_norm",
                    "train/staleness_mean", "train/staleness_max")

    def __init__(self, cfg: Config, model: nn.Module, device: torch.device):
        self.cfg = cfg.a3c
        self.device = device
        self.model = model.to(device)
        self.optimizer = make_adam(self.model.parameters(), self.cfg.lr)
        self.updates = 0
        self.staleness: deque[int] = deque(maxlen=200)
        self.stats: dict[str, deque[float]] = {}

    def on_message(self, msg: Message) -> str | None:
        """Apply one gradient; returns a drop reason, or None when applied."""
        staleness = self.updates - msg.param_version
        if staleness > self.cfg.max_staleness or staleness < 0:
            return "stale" if staleness > 0 else "future_version"
        try:
            assign_grads(self.model, {k: v for k, v in msg.arrays.items()})
        except ValueError:
            return "shape"
        self.optimizer.step()
        self.updates += 1
        self.staleness.append(staleness)
        for k in ("policy_loss", "value_loss", "entropy", "grad_norm"):
            if k in msg.meta:
                self.stats.setdefault(k, deque(maxlen=100)).append(float(msg.meta[k]))
        return None

    def update(self) -> bool:
        return False  # A3C updates as gradients arrive

    def metrics(self) -> dict[str, float]:
        out = {f"loss/{k}": float(np.mean(v)) for k, v in self.stats.items() if v}
        if self.staleness:
            out["train/staleness_mean"] = float(np.mean(self.staleness))
            out["train/staleness_max"] = float(np.max(self.staleness))
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])


class ApexLearnerCore:
    kind = "transitions"
    metric_names = ("loss/td_loss", "loss/q_mean", "train/replay_size", "train/beta")

    def __init__(self, cfg: Config, model: nn.Module, device: torch.device, obs_shape: tuple[int, ...]):
        a = cfg.apex
        self.cfg = a
        self.device = device
        self.model = model.to(device)
        self.target = copy.deepcopy(self.model)
        self.optimizer = make_adam(self.model.parameters(), a.lr)
        camera = cfg.env.observation == "camera"
        frame_shape = tuple(obs_shape[1:]) if camera else tuple(obs_shape)
        stack = obs_shape[0] if camera else 1
        dtype = np.uint8 if camera else np.float32
        need = PrioritizedReplay.estimate_bytes(a.capacity, frame_shape, stack, dtype)
        avail = _available_memory()
        if avail and need > 0.8 * avail:
            raise ConfigError(f"apex.capacity = {a.capacity} needs about {need / 2**30:.1f} GiB of replay memory, "
                              f"but only {avail / 2**30:.1f} GiB is available; lower apex.capacity")
        self.replay = PrioritizedReplay(a.capacity, frame_shape, dtype, stack=stack, alpha=a.priority_alpha,
                                        beta=a.priority_beta, seed=cfg.train.seed)
        self.updates = 0
        self.inserted = 0  # transitions accepted into replay, for the replay-ratio cap
        self.stats: dict[str, deque[float]] = {}

    def on_message(self, msg: Message) -> str | None:
        a = msg.arrays
        try:
            self.inserted += self.replay.add(msg.actor_id, a["frame_serials"], a["frames"], a["obs_refs"], a["next_obs_refs"],
                            a["actions"], a["returns"], a["discounts"], a["dones"], a["priorities"])
        except (KeyError, ValueError):
            return "shape"
        return None

    def beta(self) -> float:
        frac = min(1.0, self.updates / self.cfg.beta_anneal_updates)
        return self.cfg.priority_beta + frac * (1.0 - self.cfg.priority_beta)

    def update(self) -> bool:
        if len(self.replay) < self.cfg.min_replay:
            return False
        ratio = self.cfg.max_replay_ratio
        if ratio and (self.updates + 1) * self.cfg.batch_size > ratio * self.inserted:
            return False  # sampled enough per new transition: leave the CPU to the actors
        b = self.replay.sample(self.cfg.batch_size, beta=self.beta())
        dev = self.device
        obs = torch.from_numpy(b["obs"]).to(dev)
        next_obs = torch.from_numpy(b["next_obs"]).to(dev)
        if obs.dim() == 3 and self.replay.stack == 1:  # vector observations: (B, 1, d) -> (B, d)
            obs, next_obs = obs[:, 0], next_obs[:, 0]
        q = self.model(obs)
        with torch.no_grad():
            next_online = self.model(next_obs) if self.cfg.double else None
            targets = td_targets(torch.from_numpy(b["returns"]).to(dev), torch.from_numpy(b["discounts"]).to(dev),
                                 torch.from_numpy(b["dones"]).to(dev), self.target(next_obs), next_online,
                                 double=self.cfg.double)
        loss, td = dqn_loss(q, torch.from_numpy(b["actions"]).to(dev), targets,
                            torch.from_numpy(b["weights"]).to(dev), huber=self.cfg.huber)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        clip_grad_norm(self.model.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()
        self.replay.update_priorities(b["indices"], td.cpu().numpy())
        self.updates += 1
        if self.updates % self.cfg.target_sync_every == 0:
            self.target.load_state_dict(self.model.state_dict())
        self.stats.setdefault("td_loss", deque(maxlen=100)).append(float(loss.detach()))
        self.stats.setdefault("q_mean", deque(maxlen=100)).append(float(q.detach().mean()))
        return True

    def metrics(self) -> dict[str, float]:
        out = {f"loss/{k}": float(np.mean(v)) for k, v in self.stats.items() if v}
        out["train/replay_size"] = float(len(self.replay))
        out["train/beta"] = self.beta()
        return out

    def state_dict(self, with_replay: bool = False) -> dict[str, Any]:
        state = {"model": self.model.state_dict(), "target": self.target.state_dict(),
                 "optimizer": self.optimizer.state_dict(), "updates": self.updates, "inserted": self.inserted}
        if with_replay:
            state["replay"] = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.replay.state_dict().items()}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])
        self.inserted = int(state.get("inserted", 0))
        if "replay" in state:
            self.replay.load_state_dict({k: v.numpy() for k, v in state["replay"].items()})


def _available_memory() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


class Learner:
    """Shell: receive, apply, publish, evaluate-on-schedule, log, checkpoint, stop at the budget."""

    PUBLISH_EVERY_SECONDS = 1.0  # also re-publish on a timer so late or restarted actors get parameters
    EVAL_REPEAT_SECONDS = 3.0  # re-send an unanswered evaluation request (PUB/SUB may drop; a restarted evaluator)

    def __init__(self, cfg: Config, core: Any, transport: Any, rundir: RunDir, run_id: str,
                 resume: dict[str, Any] | None = None, echo: bool = True):
        self.cfg, self.core, self.transport, self.rundir, self.run_id = cfg, core, transport, rundir, run_id
        self.echo = echo
        self.hash = config_hash(cfg)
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
        self.t0 = time.monotonic()
        self.last_seen: dict[int, float] = {}
        self.dropped: Counter[str] = Counter()
        self._last_seq: dict[int, tuple[int, int]] = {}
        self.seq_gaps = int(resume["counters"].get("seq_gaps", 0)) if resume else 0  # see handle()
        self.recent: deque[dict] = deque(maxlen=20)
        self._published_version = -1
        self._published_at = 0.0
        # the evaluation request of the newest epoch: parameters as they were when it ended
        self._eval_request: Message | None = None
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
        if msg.kind == self.core.kind:
            self.steps += int(msg.meta.get("steps", 0))
            # transitions are off-policy data and stay valid across a learner restart; a gradient
            # is only meaningful against the parameters of the learner that published them
            if msg.kind == "gradients" and msg.meta.get("learner") != self.incarnation:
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
                                               "vehicles_finished", "mean_reward", "teleports", "sim_error")})
        self.rundir.append_row("episodes", row)
        every = self.cfg.train.eval_every_episodes
        if every and self.episodes // every > self.eval_epoch:
            self.eval_epoch = self.episodes // every
            self.request_eval(new_epoch=True)

    def _on_eval(self, msg: Message) -> None:
        rows = msg.meta.get("rows", [])
        for r in rows:  # time_s: the run's wall-clock when these parameters were published (learning speed)
            self.rundir.append_row("eval", {"time_s": r.pop("params_elapsed_s", round(self.elapsed, 2)),
                                            "eval_seconds": round(float(msg.meta.get("seconds", 0.0)), 2), **r})
        self.eval_answered = max(self.eval_answered, int(msg.meta.get("epoch") or 0))
        if rows:
            summary = {"epoch": msg.meta.get("epoch"), "param_version": msg.param_version,
                       **{k: float(np.mean([r[k] for r in rows])) for k in ("mean_waiting_time", "mean_queue", "mean_reward")}}
            self.eval_history.append(summary)
            self.rundir.log(f"eval epoch {summary['epoch']} (params v{msg.param_version}): waiting "
                            f"{summary['mean_waiting_time']:.2f} s, queue {summary['mean_queue']:.2f}, "
                            f"reward {summary['mean_reward']:.3f}", echo=self.echo)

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
            for k in ("mean_reward", "mean_waiting_time", "mean_queue"):
                row[f"train/{k}"] = float(np.mean([e[k] for e in self.recent]))
        row.update(self.core.metrics())
        if self.eval_history:
            row["eval/epoch"] = self.eval_history[-1]["epoch"]
            row["eval/mean_waiting_time"] = self.eval_history[-1]["mean_waiting_time"]
            row["eval/mean_queue"] = self.eval_history[-1]["mean_queue"]
            row["eval/mean_reward"] = self.eval_history[-1]["mean_reward"]
        self.rundir.append_row("metrics", row)
        last_eval = (f"{self.eval_history[-1]['mean_waiting_time']:.2f} s (epoch {self.eval_history[-1]['epoch']})"
                     if self.eval_history else "-")
        self.rundir.log(f"steps {self.steps} ({row['perf/steps_per_s']:.1f}/s) | episodes {self.episodes} | "
                        f"updates {self.core.updates} ({row['perf/updates_per_s']:.1f}/s) | "
                        f"last eval waiting {last_eval}", echo=self.echo)
        self._last_log = now
        self._log_mark = (self.steps, self.core.updates, now)

    # ------------------------------------------------------------- checkpoints
    def checkpoint(self) -> None:
        core_state = (self.core.state_dict(with_replay=self.cfg.apex.save_replay)
                      if isinstance(self.core, ApexLearnerCore) else self.core.state_dict())
        state = {**core_state,
                 "counters": {"steps": self.steps, "episodes": self.episodes, "updates": self.core.updates,
                              "eval_epoch": self.eval_epoch, "elapsed_s": self.elapsed,
                              "actor_episodes": {str(k): v for k, v in self.actor_episodes.items()},
                              "contributions": {str(k): v for k, v in self.contributions.items()},
                              "seq_gaps": self.seq_gaps},
                 "run_id": self.run_id, "config": self.cfg.to_toml(), "eval_history": self.eval_history,
                 "torch_rng": torch.get_rng_state(), "rng": self._rng_states()}
        self.rundir.save_checkpoint(state, self.core.updates)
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
        out = {"python": json.dumps([py[0], list(py[1]), py[2]]),
               "numpy": json.dumps([name, keys.tolist(), int(pos), int(has_gauss), float(cached)])}
        replay = getattr(self.core, "replay", None)
        if replay is not None:  # prioritized sampling; saved even when the replay contents are not
            out["replay"] = json.dumps(replay._rng.bit_generator.state)
        return out

    def _set_rng_states(self, states: dict[str, str]) -> None:
        if "python" in states:
            v, internal, gauss = json.loads(states["python"])
            random.setstate((v, tuple(internal), gauss))
        if "numpy" in states:
            name, keys, pos, has_gauss, cached = json.loads(states["numpy"])
            np.random.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
        replay = getattr(self.core, "replay", None)
        if replay is not None and "replay" in states:
            replay._rng.bit_generator.state = json.loads(states["replay"])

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

    def finish(self) -> None:
        """Final checkpoint and a stop broadcast (actors exit when they see it)."""
        self._maybe_log(force=True)
        self.checkpoint()
        for _ in range(3):  # PUB/SUB may drop one message; actors that miss all three time out on their own
            self.publish(stop=True)
            time.sleep(0.05)
        self.rundir.log(f"done: {self.steps} steps, {self.episodes} episodes, {self.core.updates} updates in "
                        f"{self.elapsed:.1f} s; dropped {dict(self.dropped) or 'none'}; "
                        f"messages missing in sequence {self.seq_gaps}", echo=self.echo)
