"""The agent's network as the config describes it, and how each role picks actions with it.

Shared by actors (sampling / epsilon-greedy), the evaluator and checkpoint controllers (greedy),
and the learner (which builds the same network without a simulator: shapes come from the
network file via `signal_layout`).
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .config import Config
from .models import build_model
from .scenario import load_scenario, signal_layout


def head_for(algo: str) -> str:
    return "actor_critic" if algo == "a3c" else "q"


def observation_shape(cfg: Config, n_incoming: int, n_actions: int) -> tuple[int, ...]:
    e = cfg.env
    if e.observation == "camera":
        return (e.frame_stack, e.frame_size, e.frame_size)
    return (n_incoming + n_actions,)


def policy_spec(cfg: Config) -> tuple[tuple[int, ...], int]:
    """(observation shape, number of actions) of the configured scenario, without SUMO."""
    greens, incoming = signal_layout(load_scenario(cfg.scenario))
    return observation_shape(cfg, len(incoming), len(greens)), len(greens)


def build_policy(cfg: Config, obs_shape: tuple[int, ...] | None = None, n_actions: int | None = None) -> nn.Module:
    if obs_shape is None or n_actions is None:
        obs_shape, n_actions = policy_spec(cfg)
    return build_model(cfg.env.observation, head_for(cfg.train.algo), obs_shape, n_actions,
                       dueling=cfg.model.dueling and cfg.train.algo == "apex", hidden=cfg.model.snn_hidden)


def as_batch(obs: np.ndarray, device: torch.device | str = "cpu") -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(obs)).unsqueeze(0).to(device)


@torch.no_grad()
def action_scores(model: nn.Module, obs: np.ndarray) -> torch.Tensor:
    """Logits (actor-critic) or Q-values (Q network) for one observation, shape (A,)."""
    out = model(as_batch(obs))
    return (out[0] if isinstance(out, tuple) else out)[0]


def greedy_action(model: nn.Module, obs: np.ndarray) -> int:
    return int(torch.argmax(action_scores(model, obs)).item())
