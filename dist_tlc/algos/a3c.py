"""A3C (paper Algorithm 2; Mnih et al. 2016): the maths, the actor and learner cores, the registry entry.

- `n_step_returns`, `a3c_loss`: pure functions, unit-tested against hand computations.
- `A3CActorCore`: rolls out up to M decisions with the current policy, computes the
  actor-critic gradient locally and sends it (message kind "gradients").
- `A3CLearnerCore`: applies each gradient with Adam as it arrives, dropping those more than
  `a3c.max_staleness` versions old (or, with `a3c.late_gradients = "scale"`, applying them weighted
  by max_staleness / staleness); with `a3c.accumulate = N > 1`, the gradients that arrive
  within one pass of the learner's loop (at most N) are applied as one step on their mean.
Gradient clipping: torch.nn.utils.clip_grad_norm_ (re-exported here as `clip_grad_norm`).
"""
from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.nn.utils import clip_grad_norm_ as clip_grad_norm

from ..models import ActorCritic, _check_names_shapes, assign_grads, grads_to_arrays
from .core import LOGIT_MASK, Algo, ArrayLayout, EpisodeStepper, SignalSpecs, agent_rows, make_adam, masked, mean_stats

if TYPE_CHECKING:
    from ..config import Config, ModelConfig
    from ..transport.messages import Message

__all__ = ["n_step_returns", "a3c_loss", "clip_grad_norm", "A3CActorCore", "A3CLearnerCore", "ALGO"]


def n_step_returns(
    rewards: torch.Tensor,
    dones: torch.Tensor,
    bootstrap_value: float | torch.Tensor,
    gamma: float,
) -> torch.Tensor:
    """Discounted n-step return targets R_t for one rollout of T steps.

    R_t = r_t + gamma * R_{t+1} * (1 - done_t), with R_T = bootstrap_value.
    dones[t] is True when the episode terminated *after* step t (so nothing later is summed in).

    bootstrap_value: the caller passes 0 when the rollout ended in a terminal state, and V(s_T)
    (the critic's value of the state after the last step) when the rollout was cut by the
    rollout length or by a time limit (truncation is not termination, so it must bootstrap).
    Returns a detached float tensor of shape (T,).
    """
    if rewards.dim() != 1:
        raise ValueError(f"rewards must be 1-D (T,), got shape {tuple(rewards.shape)}")
    if dones.shape != rewards.shape:
        raise ValueError(f"dones shape {tuple(dones.shape)} != rewards shape {tuple(rewards.shape)}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1], got {gamma}")
    rewards = rewards.detach().float()
    not_done = 1.0 - dones.detach().float()
    ret = torch.as_tensor(bootstrap_value, dtype=torch.float32).detach().reshape(())
    out = torch.empty_like(rewards)
    for t in range(rewards.shape[0] - 1, -1, -1):
        ret = rewards[t] + gamma * ret * not_done[t]
        out[t] = ret
    return out


def a3c_loss(
    logits: torch.Tensor,
    values: torch.Tensor,
    actions: torch.Tensor,
    returns: torch.Tensor,
    value_coef: float = 0.5,
    entropy_coef: float = 0.01,
) -> tuple[torch.Tensor, dict[str, float]]:
    """Actor-critic loss for one rollout.

    advantage A_t = R_t - V(s_t).detach()          (no policy gradient flows into the critic)
    policy_loss   = -mean_t(log pi(a_t|s_t) * A_t)
    value_loss    = 0.5 * mean_t((R_t - V(s_t))^2)  (reported without value_coef)
    entropy       = mean_t H(pi(.|s_t))
    loss          = policy_loss + value_coef * value_loss - entropy_coef * entropy
    So with the default value_coef=0.5 the squared error is weighted 0.25 in total.

    Shapes: logits (T, A), values (T,), actions (T,) int, returns (T,).
    Returns (loss, stats) with stats python floats: policy_loss, value_loss, entropy, advantage_mean.
    """
    if logits.dim() != 2:
        raise ValueError(f"logits must be (T, A), got shape {tuple(logits.shape)}")
    t = logits.shape[0]
    for name, x in (("values", values), ("actions", actions), ("returns", returns)):
        if tuple(x.shape) != (t,):  # catches (T,1) vs (T,) which would silently broadcast
            raise ValueError(f"{name} must have shape ({t},), got {tuple(x.shape)}")
    returns = returns.detach().float()
    log_probs = F.log_softmax(logits, dim=1)
    log_pi_a = log_probs.gather(1, actions.long().unsqueeze(1)).squeeze(1)
    advantage = returns - values.detach()
    policy_loss = -(log_pi_a * advantage).mean()
    value_loss = 0.5 * (returns - values).pow(2).mean()
    entropy = -(log_probs.exp() * log_probs).sum(dim=1).mean()
    loss = policy_loss + value_coef * value_loss - entropy_coef * entropy
    stats = {
        "policy_loss": float(policy_loss.detach()),
        "value_loss": float(value_loss.detach()),
        "entropy": float(entropy.detach()),
        "advantage_mean": float(advantage.mean()),
    }
    return loss, stats


class A3CActorCore:
    """Paper Algorithm 2 on one actor: up to M decisions of every signal of its simulation with the
    current policy (one forward for all K signals per decision), then one gradient over the M x K
    samples. Each signal's returns bootstrap from its own V(s_T); actions a signal does not have
    are masked out of its policy."""

    def __init__(self, cfg: "Config", model: nn.Module, specs: "SignalSpecs", seed: int):
        self.cfg = cfg.a3c
        self.model = model
        self.gen = torch.Generator().manual_seed(seed)
        self.n_agents = specs.n_agents
        mask = torch.from_numpy(np.asarray(specs.action_mask, bool))
        self.mask = None if bool(mask.all()) else mask  # one signal, or all with the same greens: nothing to mask
        self.agent = agent_rows(model, self.n_agents)
        self.last_rollout: dict[str, Any] | None = None  # kept for tests and debugging

    def rejoin(self, runner: EpisodeStepper) -> None:
        """A new learner incarnation: nothing to discard, since every rollout starts after a
        parameter sync and the learner drops gradients stamped with another incarnation."""

    def collect(self, runner: EpisodeStepper) -> tuple[dict[str, np.ndarray], dict[str, Any], int]:
        obs_l, actions, rewards = [], [], []
        terminated = ended = False
        last_obs = None
        K = self.n_agents
        for _ in range(self.cfg.rollout_steps):
            obs = runner.ensure_started()  # (K, ...): every signal's observation
            with torch.no_grad():
                logits, _ = self.model(torch.from_numpy(obs), self.agent)
            probs = torch.softmax(masked(logits, self.mask, LOGIT_MASK), 1)
            a = torch.multinomial(probs, 1, generator=self.gen)[:, 0]
            next_obs, r, terminated, truncated, _ = runner.step(a.numpy())
            obs_l.append(obs)
            actions.append(a)
            rewards.append(np.asarray(r, np.float64).reshape(K))
            last_obs = next_obs
            if terminated or truncated:
                ended = True
                break
        T = len(actions)
        batch = torch.from_numpy(np.stack(obs_l))  # (T, K, ...), time-major
        flat = batch.reshape(T * K, *batch.shape[2:])
        agent = None if self.agent is None else self.agent.repeat(T)
        logits, values = self.model(flat, agent)
        if self.mask is not None:
            logits = masked(logits, self.mask.repeat(T, 1), LOGIT_MASK)
        with torch.no_grad():  # a time limit is not a terminal state: bootstrap from V(s_T)
            bootstrap = torch.zeros(K) if terminated else self.model(torch.from_numpy(last_obs), self.agent)[1]
        dones = torch.zeros(T)
        dones[-1] = float(terminated)
        r_t = torch.tensor(np.stack(rewards), dtype=torch.float32)  # (T, K)
        returns = torch.stack([n_step_returns(r_t[:, k], dones, bootstrap[k], self.cfg.gamma) for k in range(K)], 1)
        act_t = torch.stack(actions).reshape(T * K)
        loss, stats = a3c_loss(logits, values, act_t, returns.reshape(T * K), self.cfg.value_coef,
                               self.cfg.entropy_coef)
        self.model.zero_grad(set_to_none=True)
        loss.backward()
        stats["grad_norm"] = float(clip_grad_norm(self.model.parameters(), self.cfg.max_grad_norm))
        stats["loss"] = float(loss.detach())
        one = K == 1  # kept as one signal's rollout when there is one (the hand-computed loss test reads it)
        self.last_rollout = {"obs": flat, "actions": act_t, "rewards": [float(x[0]) for x in rewards] if one else rewards,
                             "bootstrap": float(bootstrap[0]) if one else bootstrap,
                             "last_obs": last_obs[0] if one else last_obs, "terminated": terminated, "ended": ended}
        return grads_to_arrays(self.model), stats, T


def assign_grads_pinned(model: nn.Module, arrays: dict[str, np.ndarray]) -> None:
    """assign_grads for a model on CUDA: each gradient goes through a page-locked host buffer
    (one copy out of the decoded message) and an asynchronous copy to the device, ordered before
    the optimizer step on the same stream. PyTorch's caching host allocator keeps a buffer until
    its copy is done, so dropping it here is safe."""
    params = dict(model.named_parameters())
    _check_names_shapes("assign_grads", {k: tuple(p.shape) for k, p in params.items()}, arrays)
    for name, p in params.items():
        host = torch.empty(p.shape, dtype=p.dtype, pin_memory=True)
        host.numpy()[...] = arrays[name]
        p.grad = host.to(p.device, non_blocking=True)


class A3CLearnerCore:
    """Applies each actor gradient with Adam as it arrives (bounded staleness).

    With `a3c.accumulate = N > 1` a gradient that passes the checks is added to a running sum
    instead, and `update()` (once per pass of the learner's loop, after the messages that were
    waiting) applies their mean as one Adam step, as does the N-th gradient of a batch at once.
    So with many actors the parameter version advances once per batch rather than once per
    gradient, and a gradient's staleness (versions since the parameters it was computed with)
    stays near the number of passes an actor's rollout takes instead of growing with the actor
    count. The mean, not the sum: Adam's step size does not depend on the gradient's scale, and
    the mean of B gradients is a lower-variance estimate of the same expected gradient, so the
    learning rate stays as configured. With one actor, or gradients that arrive one per pass,
    every batch holds one gradient and the update is the same as with N = 1.
    """

    metric_names = ("loss/policy_loss", "loss/value_loss", "loss/entropy", "loss/grad_norm",
                    "train/staleness_mean", "train/staleness_max", "train/gradients_per_update")

    def __init__(self, cfg: "Config", model: nn.Module, device: torch.device):
        self.cfg = cfg.a3c
        if self.cfg.late_gradients == "scale":
            self.metric_names = (*self.metric_names, "train/late_weight_mean")
        self.device = device
        self.model = model.to(device)
        self.optimizer = make_adam(self.model.parameters(), self.cfg.lr)
        self.updates = 0
        self.staleness: deque[int] = deque(maxlen=200)
        self.weights: deque[float] = deque(maxlen=200)  # late_gradients = 'scale': the factor of each applied gradient
        self.stats: dict[str, deque[float]] = {}
        self._sum: dict[str, np.ndarray] | None = None  # a3c.accumulate > 1: the batch's gradient sum
        self._in_sum = 0
        self.batch_sizes: deque[int] = deque(maxlen=200)
        self._shapes = {k: tuple(p.shape) for k, p in self.model.named_parameters()}

    def on_message(self, msg: "Message") -> str | None:
        """Apply one gradient; returns a drop reason, or None when applied. An actor clips its
        gradient to a3c.max_grad_norm, so a longer one is no actor's ("grad_norm"): applied, a
        huge one (1e20 is finite) would overflow Adam's second moment and freeze those weights."""
        staleness = self.updates - msg.param_version
        if staleness < 0:
            return "future_version"
        weight = self._weight(staleness)
        if weight is None:
            return "stale"
        with np.errstate(over="ignore"):  # float32 sums: an overflow is inf, which fails the comparison as it should
            norm = math.sqrt(sum(float(np.dot(g.reshape(-1), g.reshape(-1))) for g in msg.arrays.values()))
        if not norm <= self.cfg.max_grad_norm * 1.01:  # 1%: float32 rounding of two norms, far from an attack
            return "grad_norm"
        arrays = msg.arrays if weight == 1.0 else {k: v * np.float32(weight) for k, v in msg.arrays.items()}
        if self.cfg.accumulate > 1:
            try:
                _check_names_shapes("gradients", self._shapes, arrays)
            except ValueError:
                return "shape"
            if self._sum is None:
                self._sum = {k: np.array(v, dtype=np.float32) for k, v in arrays.items()}
            else:
                for k, v in arrays.items():
                    self._sum[k] += v
            self._in_sum += 1
            self._took(staleness, msg, weight)
            if self._in_sum >= self.cfg.accumulate:
                self._apply_sum()
            return None
        try:
            self._step(arrays)
        except ValueError:
            return "shape"
        self._took(staleness, msg, weight)
        return None

    def _weight(self, staleness: int) -> float | None:
        """The factor a gradient `staleness` versions old is applied with, or None to drop it:
        1 within max_staleness; beyond it None (late_gradients 'drop') or max_staleness /
        staleness ('scale', up to staleness_limit), so a gradient counts less the older the
        parameters it was computed with (Zhang et al. 2016, "Staleness-aware Async-SGD")."""
        cfg = self.cfg
        if staleness <= cfg.max_staleness:
            return 1.0
        if cfg.late_gradients == "drop" or staleness > cfg.staleness_limit:
            return None
        return cfg.max_staleness / staleness

    def _step(self, arrays: dict[str, np.ndarray]) -> None:
        if self.device.type == "cuda":
            assign_grads_pinned(self.model, arrays)
        else:
            assign_grads(self.model, dict(arrays))
        self.optimizer.step()
        self.updates += 1

    def _took(self, staleness: int, msg: "Message", weight: float) -> None:
        self.staleness.append(staleness)
        self.weights.append(weight)
        for k in ("policy_loss", "value_loss", "entropy", "grad_norm"):
            if k in msg.meta:
                self.stats.setdefault(k, deque(maxlen=100)).append(float(msg.meta[k]))

    def _apply_sum(self) -> None:
        """One Adam step on the mean of the batch's gradients."""
        assert self._sum is not None and self._in_sum > 0
        n, total = self._in_sum, self._sum
        self._sum, self._in_sum = None, 0
        if n > 1:
            for v in total.values():
                v /= np.float32(n)
        self._step(total)
        self.batch_sizes.append(n)

    def update(self) -> bool:
        """With a3c.accumulate > 1: apply what arrived since the last update (True if a step was
        taken). Otherwise A3C updates as gradients arrive and this does nothing."""
        if self._in_sum:
            self._apply_sum()
            return True
        return False

    def metrics(self) -> dict[str, float]:
        out = mean_stats(self.stats)
        if self.staleness:
            out["train/staleness_mean"] = float(np.mean(self.staleness))
            out["train/staleness_max"] = float(np.max(self.staleness))
        if self.cfg.late_gradients == "scale" and self.weights:
            out["train/late_weight_mean"] = float(np.mean(self.weights))
        if self.batch_sizes:
            out["train/gradients_per_update"] = float(np.mean(self.batch_sizes))
        return out

    def state_dict(self) -> dict[str, Any]:
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(), "updates": self.updates}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates = int(state["updates"])

    def rng_states(self) -> dict[str, str]:
        return {}  # draws nothing at random

    def set_rng_states(self, states: dict[str, str]) -> None:
        pass


def _network(torso: nn.Module, n_actions: int, model_cfg: "ModelConfig") -> nn.Module:
    return ActorCritic(torso, n_actions)


def gradient_arrays(cfg: "Config", model: nn.Module, specs: SignalSpecs) -> tuple[dict[str, ArrayLayout], int]:
    """A gradient message: one float32 array per parameter, shaped like it (models.grads_to_arrays)."""
    params = dict(model.named_parameters())
    return ({name: ("float32", tuple(p.shape), True) for name, p in params.items()},
            sum(4 * p.numel() for p in params.values()))


ALGO = Algo(
    name="a3c", message_kind="gradients", on_policy=True, network=_network,
    make_actor_core=lambda cfg, model, specs, actor_id, n_actors, seed: A3CActorCore(cfg, model, specs, seed),
    make_learner_core=lambda cfg, model, specs, device: A3CLearnerCore(cfg, model, device),
    message_is_update=True, decisions_per_message=lambda cfg: cfg.a3c.rollout_steps, message_arrays=gradient_arrays,
)
