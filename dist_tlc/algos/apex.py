"""Ape-X DQN (paper Algorithm 1; Horgan et al. 2018): the actor and learner cores and the registry entry.

- `ApexActorCore`: acts epsilon-greedy with its rung of the epsilon ladder, builds n-step
  transitions with initial priorities from its own Q values, and sends each frame once
  (transitions reference frames by serial number; message kind "transitions").
- `ApexLearnerCore`: prioritized replay fed by actor transitions; samples, updates, writes back
  priorities, syncs the target network. With `apex.prefetch` a `ReplaySampler` thread draws and
  assembles the next minibatch while the current one trains.
The DQN maths (targets, loss, priorities, n-step accumulator, epsilon ladder) is in `dqn.py`.
"""
from __future__ import annotations

import copy
import json
import queue
import threading
import time
from collections import OrderedDict, deque
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
import torch
from torch import nn

from ..host import available_memory
from ..models import QNetwork
from ..observations import FrameStack
from ..replay import PrioritizedReplay
from .a3c import clip_grad_norm
from .core import Algo, ArrayLayout, EpisodeStepper, SignalSpecs, agent_rows, make_adam, masked, mean_stats
from .dqn import NStepAccumulator, apex_epsilons, dqn_loss, initial_priorities, td_targets

if TYPE_CHECKING:
    from ..config import Config, ModelConfig
    from ..observations import Observation
    from ..transport.messages import Message

__all__ = ["ApexActorCore", "ApexLearnerCore", "ReplaySampler", "ALGO"]


class ApexActorCore:
    """Ape-X actor over every signal of its simulation: each signal acts epsilon-greedy with its own
    rung of the epsilon ladder (the ladder spans (actor, signal) pairs), builds its own n-step
    transitions with initial priorities from the actor's Q (one forward for all signals per
    decision), and sends each of its frames once (transitions reference frames by serial number;
    each signal's frames are their own stream in replay)."""

    def __init__(self, cfg: "Config", model: nn.Module, specs: SignalSpecs, actor_id: int, n_actors: int,
                 seed: int):
        a = cfg.apex
        self.cfg, self.model, self.observation = a, model, specs.observation
        self.n_agents = K = specs.n_agents
        ladder = apex_epsilons(n_actors * K, a.eps_base, a.eps_alpha)
        self.epsilons = [ladder[min(actor_id * K + k, n_actors * K - 1)] for k in range(K)]
        self.epsilon = self.epsilons[0]
        self.rng = np.random.default_rng(seed)
        self.stack = self.observation.stack
        self.n_greens = np.asarray(specs.action_mask, bool).sum(axis=1)
        self.agent = agent_rows(model, K)
        self.nstep = [NStepAccumulator(a.n_step, a.gamma) for _ in range(K)]
        # frame serials start at the wall clock in microseconds, so a restarted actor never reuses one
        self.next_serial = int(time.time() * 1e6)
        self.refs: list[FrameStack[int]] = [FrameStack(self.stack) for _ in range(K)]  # each signal's frames
        self.new_frames: list[tuple[int, int, np.ndarray]] = []  # (signal, serial, frame)
        self.q_of: OrderedDict[int, np.ndarray] = OrderedDict()  # a signal's newest frame serial -> Q(stack)

    def _scores(self, obs: np.ndarray) -> np.ndarray:
        """Q of every signal's observation, one forward: (K, A)."""
        with torch.no_grad():
            return self.model(torch.from_numpy(obs), self.agent).numpy()

    def _add_frames(self, obs: np.ndarray, fresh_episode: bool) -> None:
        q = self._scores(obs)
        for k in range(self.n_agents):
            serial = self.next_serial
            self.next_serial += 1
            self.new_frames.append((k, serial, np.array(self.observation.newest_frame(obs[k]))))
            if fresh_episode:  # the observation's stack starts as copies of the first frame; so do the refs
                self.refs[k].restart(serial)
            else:
                self.refs[k].append(serial)
            self.q_of[serial] = q[k]
        while len(self.q_of) > 4 * (self.cfg.n_step + self.stack + self.cfg.send_every) * self.n_agents:
            self.q_of.popitem(last=False)

    def rejoin(self, runner: EpisodeStepper) -> None:
        """A new learner incarnation: it may never have seen our frames (a resume without the saved
        replay, or frames sent after its checkpoint). Drop the n-step windows, whose transitions
        reference them, and send the current observations' frames again under new serials."""
        self.nstep = [NStepAccumulator(self.cfg.n_step, self.cfg.gamma) for _ in range(self.n_agents)]
        self.new_frames, self.q_of = [], OrderedDict()
        for refs in self.refs:
            refs.clear()
        if runner.obs is None:
            return  # between episodes: the next reset starts fresh stacks anyway
        obs = runner.obs
        for k in range(self.n_agents):
            for frame in self.observation.frames_in(obs[k]):
                self.new_frames.append((k, self.next_serial, np.array(frame)))
                self.refs[k].append(self.next_serial)
                self.next_serial += 1
        q = self._scores(obs)
        for k in range(self.n_agents):
            self.q_of[self.refs[k][-1]] = q[k]

    def collect(self, runner: EpisodeStepper) -> tuple[dict[str, np.ndarray], dict[str, Any], int]:
        out: list[tuple[int, Any]] = []
        steps = 0
        K = self.n_agents
        for _ in range(self.cfg.send_every):
            if runner.at_boundary:
                self._add_frames(runner.ensure_started(), fresh_episode=True)
            refs = [tuple(r) for r in self.refs]
            actions = np.empty(K, np.int64)
            for k in range(K):
                q, n = self.q_of[refs[k][-1]], int(self.n_greens[k])
                actions[k] = (int(self.rng.integers(n)) if self.rng.random() < self.epsilons[k]
                              else int(np.argmax(q[:n])))
            next_obs, r, term, trunc, _ = runner.step(actions)
            steps += 1
            self._add_frames(next_obs, fresh_episode=False)
            r = np.asarray(r, np.float64).reshape(K)
            for k in range(K):
                out += [(k, tr) for tr in self.nstep[k].push(refs[k], int(actions[k]), float(r[k]), done=term,
                                                            truncated=trunc, next_obs_ref=tuple(self.refs[k]))]
            if term or trunc:
                break  # batches end at episode ends, so an evaluator may borrow the env in between
        return self._pack(out), {"epsilon": self.epsilon}, steps

    def _pack(self, trans: list[tuple[int, Any]]) -> dict[str, np.ndarray]:
        frames = self.new_frames
        self.new_frames = []
        t = len(trans)
        agents = np.array([k for k, _ in trans], np.int64)
        obs_refs = np.array([tr.obs_ref for _, tr in trans], np.int64).reshape(t, self.stack)
        next_refs = np.array([tr.next_obs_ref for _, tr in trans], np.int64).reshape(t, self.stack)
        actions = np.array([tr.action for _, tr in trans], np.int64)
        returns = np.array([tr.n_step_return for _, tr in trans], np.float32)
        discounts = np.array([tr.discount for _, tr in trans], np.float32)
        dones = np.array([tr.done for _, tr in trans], np.bool_)
        n_act = len(next(iter(self.q_of.values())))
        q_s = np.array([self.q_of[r[-1]] for r in obs_refs]).reshape(t, n_act)
        q_n = np.array([self.q_of[r[-1]] for r in next_refs]).reshape(t, n_act)
        if t and (self.n_greens < n_act).any():  # a signal's padded actions are no next action of its
            q_n = np.where(np.arange(n_act)[None, :] < self.n_greens[agents][:, None], q_n, -np.inf)
        prios = initial_priorities(q_s, actions, returns, discounts, dones, q_n) if t else np.zeros(0, np.float32)
        fshape = frames[0][2].shape if frames else ()
        return {"frame_serials": np.array([s for _, s, _ in frames], np.int64),
                "frame_agents": np.array([k for k, _, _ in frames], np.int64),
                "frames": np.stack([f for _, _, f in frames]) if frames else np.zeros((0, *fshape), np.uint8),
                "obs_refs": obs_refs, "next_obs_refs": next_refs, "actions": actions, "returns": returns,
                "discounts": discounts, "dones": dones, "priorities": prios, "agents": agents}


REF_WINDOW_PER_SIGNAL = 256  # serials a frame stream's table resolves, per signal of the actor


def replay_for(cfg: "Config", specs: SignalSpecs) -> PrioritizedReplay:
    """The prioritized replay an observation's frames fit in (frames stored once, stacks rebuilt).

    An actor numbers the frames of all its K signals with one counter, so one signal's stream
    advances ~K serials per decision: its table must span K times the serials for the same
    frames (with a fixed 256, a 16-signal grid's batch of 16 decisions overran it and 16-37% of
    the transitions were skipped as referencing forgotten frames). Tables cost 16 B per serial per
    stream: 1 MB per actor at K = 16, 4 KB x K^2 in general."""
    a, o = cfg.apex, specs.observation
    return PrioritizedReplay(a.capacity, o.frame_shape, o.dtype, stack=o.stack, alpha=a.priority_alpha,
                             beta=a.priority_beta, seed=cfg.train.seed,
                             ref_window=REF_WINDOW_PER_SIGNAL * max(1, specs.n_agents), prefault=a.prefault)


def replay_bytes(cfg: "Config", specs: SignalSpecs) -> int:
    """Memory a full replay of apex.capacity transitions needs for this observation."""
    o = specs.observation
    return PrioritizedReplay.estimate_bytes(cfg.apex.capacity, o.frame_shape, o.stack, o.dtype)


MAX_SIGNALS = 1 << 12  # frame streams in replay: actor id x MAX_SIGNALS + signal


class ReplaySampler:
    """A thread that draws minibatches ahead of the learner: `draw(u)` (the batch of update number
    u, assembled into host tensors) runs here while the learner thread trains on update u - 1.

    The queue holds `depth` batches and the thread one more, waiting to be put, so a batch is
    drawn up to depth + 1 updates before it is used, from priorities that do not yet have those
    updates' TD errors: the usual Ape-X trade-off (the replay's own lock makes add, sample and
    update_priorities safe across the threads). While it runs only this thread draws from the
    replay's random stream; `stop()` ends the thread and returns the stream's state before the
    oldest batch not handed out, so a checkpoint can rewind to what the learner actually used. An
    exception in `draw` ends the thread and is raised by the next `get()` that finds no batch."""

    def __init__(self, draw: Callable[[int], Any], rng_state: Callable[[], dict], first_update: int,
                 depth: int = 1):
        self._draw, self._rng_state = draw, rng_state
        self._queue: queue.Queue[tuple[dict, Any]] = queue.Queue(maxsize=depth)
        self._stopping = threading.Event()
        self._error: BaseException | None = None
        self._held: dict | None = None  # rng state before the draw this thread has not handed over yet
        self._next_update = first_update
        self._thread = threading.Thread(target=self._run, name="dtlc-replay-sampler", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stopping.is_set():
                self._held = self._rng_state()
                item = (self._held, self._draw(self._next_update))
                while not self._stopping.is_set():
                    try:
                        self._queue.put(item, timeout=0.05)
                        break
                    except queue.Full:
                        continue
                else:
                    return  # stopped holding a batch: _held stays, stop() rewinds to it
                self._held = None
                self._next_update += 1
        except BaseException as e:  # noqa: BLE001  (re-raised in the learner thread by get())
            self._error = e

    def get(self) -> Any:
        """The next batch, waiting for it; re-raises the exception that ended the thread."""
        while self._thread.is_alive() or not self._queue.empty():
            try:
                return self._queue.get(timeout=0.05)[1]
            except queue.Empty:
                continue
        if self._error is not None:
            raise self._error
        raise RuntimeError("the replay sampler thread has stopped")

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def stop(self) -> dict | None:
        """End the thread and drop the batches not handed out; the rng state to rewind the replay
        to (before the oldest of them), or None when every draw was handed out."""
        self._stopping.set()
        self._thread.join()
        queued = []
        while not self._queue.empty():
            queued.append(self._queue.get_nowait()[0])
        return queued[0] if queued else self._held  # queued batches are older than the held one


class ApexLearnerCore:
    """Prioritized replay fed by actor transitions; samples, updates, writes back priorities."""

    metric_names = ("loss/td_loss", "loss/q_mean", "train/replay_size", "train/beta")

    def __init__(self, cfg: "Config", model: nn.Module, specs: SignalSpecs, device: torch.device):
        from ..config import ConfigError

        a = cfg.apex
        self.cfg = a
        self.device = device
        self.obs_shape = specs.observation.shape
        self.model = model.to(device)
        self.target = copy.deepcopy(self.model)
        self.optimizer = make_adam(self.model.parameters(), a.lr)
        mask = torch.from_numpy(np.asarray(specs.action_mask, bool)).to(device)
        self.mask = None if bool(mask.all()) else mask  # (K, A): each signal's greens, for the next-state max
        self.greens = np.asarray(specs.action_mask, bool)  # (K, A): which actions each signal may send
        self.takes_agent = agent_rows(self.model, 1) is not None
        if specs.n_agents > MAX_SIGNALS:
            raise ConfigError(f"the scenario controls {specs.n_agents} signals; at most {MAX_SIGNALS} per simulation")
        need, avail = replay_bytes(cfg, specs), available_memory()
        if avail and need > 0.8 * avail:
            raise ConfigError(f"apex.capacity = {a.capacity} needs about {need / 2**30:.1f} GiB of replay memory, "
                              f"but only {avail / 2**30:.1f} GiB is available; lower apex.capacity")
        self.replay = replay_for(cfg, specs)
        # a sampler thread draws the next batch while this one trains; "auto": only on CUDA, so the
        # CPU learner stays one thread (and bit-identical to the inline loop)
        self.prefetch = a.prefetch == "true" or (a.prefetch == "auto" and device.type == "cuda")
        self.pinned = device.type == "cuda"  # batches in page-locked host memory, copied without blocking
        self._frame_dtype = torch.from_numpy(np.zeros(0, self.replay.frame_dtype)).dtype
        self._sampler: ReplaySampler | None = None  # started by the first update that samples
        self.updates = 0
        self.inserted = 0  # transitions accepted into replay, for the replay-ratio cap
        self.stats: dict[str, deque[float]] = {}

    VALUE_MAX = 1e15  # |return| and priority: finite, and far from float32's overflow once squared in the loss

    def on_message(self, msg: "Message") -> str | None:
        """Each signal's frames and transitions go to replay as their own stream. A batch with a
        value no actor of this run sends is dropped whole ("out_of_range"): a signal it does not
        control, an action that signal does not have (the update would index past Q), a discount
        outside [0, 1], a return or priority beyond VALUE_MAX."""
        a = msg.arrays
        try:
            frame_agents = a.get("frame_agents", np.zeros(len(a["frame_serials"]), np.int64))
            agents = a.get("agents", np.zeros(len(a["actions"]), np.int64))
            if self._out_of_range(a, frame_agents, agents):
                return "out_of_range"
            signals = np.unique(np.concatenate([frame_agents, agents])).tolist()
            for k in signals:
                if len(signals) == 1:  # one signal's batch: every array whole, no masked copies (the frames: 0.5 MB)
                    if len(frame_agents) != len(a["frame_serials"]):
                        raise IndexError("frame_agents and frame_serials differ in length")  # as a mask would
                    f = t = slice(None)
                else:
                    f, t = frame_agents == k, agents == k
                self.inserted += self.replay.add(msg.actor_id * MAX_SIGNALS + k, a["frame_serials"][f], a["frames"][f],
                                                 a["obs_refs"][t], a["next_obs_refs"][t], a["actions"][t],
                                                 a["returns"][t], a["discounts"][t], a["dones"][t],
                                                 a["priorities"][t], agents=agents[t])
        except (KeyError, ValueError, IndexError):
            return "shape"
        return None

    def _out_of_range(self, a: dict[str, np.ndarray], frame_agents: np.ndarray, agents: np.ndarray) -> bool:
        k, n = self.greens.shape
        if ((frame_agents.size and not 0 <= frame_agents.min() <= frame_agents.max() < k)
                or (agents.size and not 0 <= agents.min() <= agents.max() < k)):
            return True
        actions = a["actions"]
        if len(actions) != len(agents):
            raise ValueError("actions and agents differ in length")  # the caller's "shape"
        if actions.size and not (0 <= actions.min() <= actions.max() < n and self.greens[agents, actions].all()):
            return True
        d, big = a["discounts"], self.VALUE_MAX
        return bool((d.size and not 0.0 <= d.min() <= d.max() <= 1.0)
                    or np.abs(a["returns"]).max(initial=0.0) > big or np.abs(a["priorities"]).max(initial=0.0) > big)

    def beta(self, updates: int | None = None) -> float:
        """The importance-weight exponent of the update after `updates` (default: the current count)."""
        frac = min(1.0, (self.updates if updates is None else updates) / self.cfg.beta_anneal_updates)
        return self.cfg.priority_beta + frac * (1.0 - self.cfg.priority_beta)

    def _draw(self, updates: int) -> dict[str, Any]:
        """The batch of the update after `updates` as host tensors (pinned on CUDA: the frame stacks
        are gathered straight into a page-locked buffer) plus the transition ids ("indices")."""
        bs = self.cfg.batch_size
        if self.pinned:
            host = torch.empty((bs, 2 * self.replay.stack, *self.replay.frame_shape), dtype=self._frame_dtype,
                               pin_memory=True)
            b = self.replay.sample(bs, beta=self.beta(updates), frames_out=host.numpy())
            out: dict[str, Any] = {k: torch.from_numpy(v).pin_memory() for k, v in b.items()
                                   if k not in ("obs", "next_obs", "indices")}
            out["frames"] = host
        else:
            b = self.replay.sample(bs, beta=self.beta(updates))
            out = {k: torch.from_numpy(v) for k, v in b.items() if k != "indices"}
        out["indices"] = b["indices"]
        return out

    def _on_device(self, b: dict[str, Any]) -> dict[str, torch.Tensor]:
        """A drawn batch on the learner's device, observations in the network's shape (B, *obs_shape)."""
        dev, batch = self.device, len(b["actions"])
        if self.pinned:  # asynchronous copies from pinned memory, ordered before the update on the stream
            t = {k: v.to(dev, non_blocking=True) for k, v in b.items() if k != "indices"}
            frames, s = t.pop("frames"), self.replay.stack
            t["obs"], t["next_obs"] = frames[:, :s], frames[:, s:]
        else:
            t = {k: v.to(dev) for k, v in b.items() if k != "indices"}
        t["obs"] = t["obs"].reshape(batch, *self.obs_shape)
        t["next_obs"] = t["next_obs"].reshape(batch, *self.obs_shape)
        return t

    def _next_batch(self) -> dict[str, Any]:
        if not self.prefetch:
            return self._draw(self.updates)
        if self._sampler is None:
            self._sampler = ReplaySampler(self._draw, self.replay.rng_state, self.updates)
        return self._sampler.get()

    def stop_sampler(self) -> None:
        """End the sampler thread (if any) and rewind the replay's random stream to before the
        batches it drew but did not hand out, as if they had never been drawn; the next update
        starts a new one. Called around checkpoints and restores, and by close()."""
        if self._sampler is not None:
            rewind = self._sampler.stop()
            self._sampler = None
            if rewind is not None:
                self.replay.set_rng_state(rewind)

    def close(self) -> None:
        """Stop the sampler thread. The shell's final checkpoint (Learner.finish) stops it too."""
        self.stop_sampler()

    def update(self) -> bool:
        if len(self.replay) < self.cfg.min_replay:
            return False
        ratio = self.cfg.max_replay_ratio
        if ratio and (self.updates + 1) * self.cfg.batch_size > ratio * self.inserted:
            return False  # sampled enough per new transition: leave the CPU to the actors
        drawn = self._next_batch()
        b = self._on_device(drawn)
        agents = b["agents"]
        agent = agents if self.takes_agent else None
        q = self.model(b["obs"], agent)
        with torch.no_grad():
            mask = None if self.mask is None else self.mask[agents]  # a signal's next action is one of its greens
            next_online = masked(self.model(b["next_obs"], agent), mask) if self.cfg.double else None
            targets = td_targets(b["returns"], b["discounts"], b["dones"], masked(self.target(b["next_obs"], agent), mask),
                                 next_online, double=self.cfg.double)
        loss, td = dqn_loss(q, b["actions"], targets, b["weights"], huber=self.cfg.huber)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        clip_grad_norm(self.model.parameters(), self.cfg.max_grad_norm)
        self.optimizer.step()
        self.replay.update_priorities(drawn["indices"], td.cpu().numpy())
        self.updates += 1
        if self.updates % self.cfg.target_sync_every == 0:
            self.target.load_state_dict(self.model.state_dict())
        self.stats.setdefault("td_loss", deque(maxlen=100)).append(float(loss.detach()))
        self.stats.setdefault("q_mean", deque(maxlen=100)).append(float(q.detach().mean()))
        return True

    def metrics(self) -> dict[str, float]:
        out = mean_stats(self.stats)
        out["train/replay_size"] = float(len(self.replay))
        out["train/beta"] = self.beta()
        return out

    def state_dict(self) -> dict[str, Any]:
        """With apex.save_replay, also the replay's contents and priorities."""
        self.stop_sampler()  # the replay's random stream as of the last update, not of the prefetched batches
        state = {"model": self.model.state_dict(), "target": self.target.state_dict(),
                 "optimizer": self.optimizer.state_dict(), "updates": self.updates, "inserted": self.inserted}
        if self.cfg.save_replay:
            state["replay"] = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in self.replay.state_dict().items()}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.stop_sampler()  # its batches were drawn from the replay being replaced
        self.model.load_state_dict(state["model"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])
        self.inserted = int(state.get("inserted", 0))
        if "replay" in state:
            self.replay.load_state_dict({k: v.numpy() for k, v in state["replay"].items()})

    def rng_states(self) -> dict[str, str]:
        # prioritized sampling; saved even when the replay contents are not
        self.stop_sampler()
        return {"replay": json.dumps(self.replay.rng_state())}

    def set_rng_states(self, states: dict[str, str]) -> None:
        self.stop_sampler()
        if "replay" in states:
            self.replay.set_rng_state(json.loads(states["replay"]))


def _network(torso: nn.Module, n_actions: int, model_cfg: "ModelConfig") -> nn.Module:
    return QNetwork(torso, n_actions, dueling=model_cfg.dueling)


def transition_arrays(cfg: "Config", model: nn.Module, specs: SignalSpecs) -> tuple[dict[str, ArrayLayout], int]:
    """A transitions message: the batch layout `ApexActorCore._pack` sends (frame_agents and agents
    may be absent: one signal), and twice the bytes of its largest batch. Per signal a batch has a
    frame per decision, one more at an episode's reset and a whole stack re-sent on a rejoin; and a
    transition per decision, plus the n-step windows an episode end flushes."""
    a, o, k = cfg.apex, specs.observation, specs.n_agents
    frame = np.dtype(o.dtype)
    i64, s = ("int64", (None,), True), o.stack
    layout = {"frame_serials": i64, "frame_agents": ("int64", (None,), False),
              "frames": (frame.name, (None, *o.frame_shape), True),
              "obs_refs": ("int64", (None, s), True), "next_obs_refs": ("int64", (None, s), True),
              "actions": i64, "returns": ("float32", (None,), True), "discounts": ("float32", (None,), True),
              "dones": ("bool", (None,), True), "priorities": ("float32", (None,), True),
              "agents": ("int64", (None,), False)}
    frames = k * (a.send_every + 1 + s)
    transitions = k * (a.send_every + a.n_step)
    per_frame = int(np.prod(o.frame_shape)) * frame.itemsize + 2 * 8  # + its serial and signal
    per_transition = 2 * s * 8 + 8 + 4 + 4 + 1 + 4 + 8
    return layout, 2 * (frames * per_frame + transitions * per_transition)


ALGO = Algo(
    name="apex", message_kind="transitions", on_policy=False, network=_network,
    make_actor_core=lambda cfg, model, specs, actor_id, n_actors, seed: ApexActorCore(
        cfg, model, specs, actor_id, n_actors, seed),
    make_learner_core=lambda cfg, model, specs, device: ApexLearnerCore(cfg, model, specs, device),
    message_is_update=False, decisions_per_message=lambda cfg: cfg.apex.send_every, learner_memory_bytes=replay_bytes,
    message_arrays=transition_arrays,
)
