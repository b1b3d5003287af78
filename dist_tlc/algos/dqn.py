"""Ape-X DQN pieces (paper Algorithm 1; Horgan et al. 2018): per-actor epsilons, n-step
transition accumulation, (double) TD targets, the prioritized-replay loss and initial priorities.

Terminal handling everywhere: a transition carries its n-step `discount` = gamma**k (k = number
of rewards actually summed) and a `done` flag; the bootstrap factor is discount * (1 - done), so a
terminal transition has effective discount 0, while a time-limit truncation (done=False) bootstraps.
"""
from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import numpy as np
import torch
import torch.nn.functional as F

__all__ = [
    "apex_epsilons",
    "NStepTransition",
    "NStepAccumulator",
    "td_targets",
    "dqn_loss",
    "initial_priorities",
]


def apex_epsilons(n_actors: int, eps: float = 0.4, alpha: float = 7.0) -> list[float]:
    """Exploration rate of each actor: eps_i = eps ** (1 + alpha * i / (N - 1)); N=1 -> [eps]."""
    if n_actors < 1:
        raise ValueError(f"n_actors must be >= 1, got {n_actors}")
    if n_actors == 1:
        return [float(eps)]
    return [float(eps ** (1.0 + alpha * i / (n_actors - 1))) for i in range(n_actors)]


class NStepTransition(NamedTuple):
    """One n-step transition: from obs_ref take action, collect n_step_return = sum_i gamma^i r_i
    over k steps, then bootstrap with discount = gamma**k from next_obs_ref unless done."""

    obs_ref: Any
    action: int
    n_step_return: float
    discount: float
    next_obs_ref: Any
    done: bool


class NStepAccumulator:
    """Turns a stream of single steps into n-step transitions (one per step).

    Refs are opaque (the caller uses frame ids). Each window of n steps is emitted as soon as its
    next observation is known: the `next_obs_ref` passed with its last step, or, if that was
    omitted, the `obs_ref` of the following push (then emission lags one push).
    At an episode end (done or truncated) every pending partial window is flushed:
      done=True      -> terminal, transitions carry done=True (target must not bootstrap);
                        next_obs_ref defaults to the last obs_ref (a placeholder never bootstrapped).
      truncated=True -> time limit, done=False, bootstrapping from next_obs_ref (required).
    If both flags are set, termination wins.
    """

    def __init__(self, n: int, gamma: float) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {gamma}")
        self.n = n
        self.gamma = gamma
        self._pending: deque[list[Any]] = deque()  # entries [obs_ref, action, reward, next_ref]

    def __len__(self) -> int:
        return len(self._pending)

    def reset(self) -> None:
        """Drop the partial window (e.g. the actor restarted mid-episode)."""
        self._pending.clear()

    def push(
        self,
        obs_ref: Any,
        action: int,
        reward: float,
        done: bool,
        truncated: bool = False,
        next_obs_ref: Any = None,
    ) -> list[NStepTransition]:
        """Record one step (obs_ref, action, reward) and return the transitions it completes."""
        out: list[NStepTransition] = []
        if self._pending and self._pending[-1][3] is None:
            self._pending[-1][3] = obs_ref  # previous step's next observation is this one
            out += self._emit_full()
        self._pending.append([obs_ref, int(action), float(reward), next_obs_ref])
        if done or truncated:
            if next_obs_ref is None:
                if not done:
                    raise ValueError("next_obs_ref is required when truncated=True (it is bootstrapped)")
                self._pending[-1][3] = obs_ref
            while self._pending:  # flush every partial window, longest first
                out.append(self._window(len(self._pending), bool(done)))
                self._pending.popleft()
        else:
            out += self._emit_full()
        return out

    def _emit_full(self) -> list[NStepTransition]:
        if len(self._pending) == self.n and self._pending[-1][3] is not None:
            tr = self._window(self.n, False)
            self._pending.popleft()
            return [tr]
        return []

    def _window(self, k: int, done: bool) -> NStepTransition:
        ret = 0.0
        for i in range(k):
            ret += (self.gamma ** i) * self._pending[i][2]
        first, last = self._pending[0], self._pending[k - 1]
        return NStepTransition(first[0], first[1], ret, self.gamma ** k, last[3], done)


def td_targets(
    rewards: torch.Tensor,
    discounts: torch.Tensor,
    dones: torch.Tensor,
    next_q_target: torch.Tensor,
    next_q_online: torch.Tensor | None = None,
    double: bool = False,
) -> torch.Tensor:
    """n-step TD target y = R + discount * (1 - done) * Q_target(s', a*) (detached, shape (B,)).

    a* = argmax_a next_q_online(s', a) if double (van Hasselt et al. 2016) else argmax of
    next_q_target. rewards are the n-step returns, discounts gamma**k, next_q_* are (B, A).
    """
    if next_q_target.dim() != 2:
        raise ValueError(f"next_q_target must be (B, A), got {tuple(next_q_target.shape)}")
    b = next_q_target.shape[0]
    for name, x in (("rewards", rewards), ("discounts", discounts), ("dones", dones)):
        if tuple(x.shape) != (b,):
            raise ValueError(f"{name} must have shape ({b},), got {tuple(x.shape)}")
    with torch.no_grad():
        if double:
            if next_q_online is None:
                raise ValueError("double=True needs next_q_online")
            if next_q_online.shape != next_q_target.shape:
                raise ValueError(
                    f"next_q_online shape {tuple(next_q_online.shape)} != next_q_target shape "
                    f"{tuple(next_q_target.shape)}"
                )
            a_star = next_q_online.argmax(dim=1, keepdim=True)
        else:
            a_star = next_q_target.argmax(dim=1, keepdim=True)
        q_next = next_q_target.gather(1, a_star).squeeze(1).float()
        return rewards.float() + discounts.float() * (1.0 - dones.float()) * q_next


def dqn_loss(
    q: torch.Tensor,
    actions: torch.Tensor,
    targets: torch.Tensor,
    weights: torch.Tensor | None = None,
    huber: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Prioritized-replay DQN loss.

    td = targets - Q(s, a); per-sample loss is Huber (smooth_l1, delta 1) or 0.5 * td^2 (equal to
    Huber for |td| < 1); loss = mean_i(w_i * l_i) with w_i the importance weights (all 1 if None).
    Returns (loss, td_errors) with td_errors detached, for the new priorities.
    """
    if q.dim() != 2:
        raise ValueError(f"q must be (B, A), got {tuple(q.shape)}")
    b = q.shape[0]
    for name, x in (("actions", actions), ("targets", targets)):
        if tuple(x.shape) != (b,):
            raise ValueError(f"{name} must have shape ({b},), got {tuple(x.shape)}")
    q_a = q.gather(1, actions.long().unsqueeze(1)).squeeze(1)
    targets = targets.detach().float()
    td = targets - q_a
    if huber:
        per_sample = F.smooth_l1_loss(q_a, targets, reduction="none", beta=1.0)
    else:
        per_sample = 0.5 * td.pow(2)
    if weights is not None:
        if tuple(weights.shape) != (b,):
            raise ValueError(f"weights must have shape ({b},), got {tuple(weights.shape)}")
        per_sample = per_sample * weights.float()
    return per_sample.mean(), td.detach()


def _np(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def initial_priorities(
    q_s: Any,
    actions: Any,
    n_step_returns: Any,
    discounts: Any,
    dones: Any,
    q_next_for_bootstrap: Any,
) -> np.ndarray:
    """|TD error| an actor assigns to its new transitions (Ape-X computes priorities locally).

    Works on numpy arrays (torch tensors are accepted and converted); returns float32 numpy (T,).
    q_s: (T, A) the actor's Q(s_t, .); q_next_for_bootstrap: (T, A) its Q(s_{t+k}, .) (max is
    taken) or (T,) already-reduced bootstrap values. The actor has one network, so no double-Q.
    """
    q_s = _np(q_s).astype(np.float64)
    if q_s.ndim != 2:
        raise ValueError(f"q_s must be (T, A), got shape {q_s.shape}")
    t = q_s.shape[0]
    actions = _np(actions).astype(np.int64)
    rets = _np(n_step_returns).astype(np.float64)
    disc = _np(discounts).astype(np.float64)
    done = _np(dones).astype(np.float64)
    for name, x in (("actions", actions), ("n_step_returns", rets), ("discounts", disc), ("dones", done)):
        if x.shape != (t,):
            raise ValueError(f"{name} must have shape ({t},), got {x.shape}")
    q_next = _np(q_next_for_bootstrap).astype(np.float64)
    if q_next.ndim == 2:
        q_next = q_next.max(axis=1)
    if q_next.shape != (t,):
        raise ValueError(f"q_next_for_bootstrap must be (T, A) or (T,) with T={t}, got {q_next.shape}")
    target = rets + disc * (1.0 - done) * q_next
    return np.abs(target - q_s[np.arange(t), actions]).astype(np.float32)
