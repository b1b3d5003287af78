"""A3C pieces (paper Algorithm 2; Mnih et al. 2016): n-step returns and the actor-critic loss.

Gradient clipping: use torch.nn.utils.clip_grad_norm_ (re-exported here as `clip_grad_norm`).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch.nn.utils import clip_grad_norm_ as clip_grad_norm

__all__ = ["n_step_returns", "a3c_loss", "clip_grad_norm"]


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
