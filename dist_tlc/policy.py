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


# ----------------------------------------------------------------- trained policies as controllers
OBS_FIELDS = ("observation", "frame_size", "frame_stack", "fov_m")  # how the policy sees
TIMING_FIELDS = ("delta_t", "yellow_time", "min_green")  # what its actions mean


class CheckpointController:
    """The greedy policy of a checkpoint (a .pt file, or a run directory: its newest checkpoint).

    The env is built with the checkpoint's observation settings (`env_config`), so a camera agent
    and the baselines can share one evaluation command; the decision timing must already agree.
    """

    program = "agent"

    def __init__(self, path: str, cfg: Config):
        from dataclasses import replace
        from pathlib import Path

        from .config import ConfigError, from_dict
        from .rundir import RunDir, load_checkpoint
        import tomllib

        p = Path(path)
        if p.is_dir():
            loaded = RunDir(p).load_latest_checkpoint()
            if loaded is None:
                raise FileNotFoundError(f"checkpoint:{path}: no readable checkpoint in {p / 'checkpoints'}")
            state, p = loaded
        elif p.is_file():
            state = load_checkpoint(p)
        else:
            raise FileNotFoundError(f"checkpoint:{path}: no such file or run directory")
        trained = from_dict(tomllib.loads(state["config"]), source=str(p))
        for f in TIMING_FIELDS:
            if getattr(trained.env, f) != getattr(cfg.env, f):
                raise ConfigError(f"checkpoint:{path} was trained with env.{f} = {getattr(trained.env, f)}, "
                                  f"the evaluation config has {getattr(cfg.env, f)}; make them equal")
        self.env_config = replace(cfg.env, **{f: getattr(trained.env, f) for f in OBS_FIELDS})
        self.trained_cfg = trained
        self.model = build_policy(replace(cfg, env=self.env_config, train=trained.train, model=trained.model))
        self.model.load_state_dict(state["model"])
        self.model.eval()
        self.name = f"{trained.train.algo}-{trained.env.observation}@{state['counters']['updates']}"
        self.path = p

    def reset(self, env: Any) -> None:
        if env.observation_space.shape != tuple(self._obs_shape()):
            raise ValueError(f"{self.path}: the env's observations have shape {env.observation_space.shape}, "
                             f"the policy expects {self._obs_shape()}")

    def _obs_shape(self) -> tuple[int, ...]:
        first = next(self.model.parameters())
        if self.env_config.observation == "camera":
            return (self.env_config.frame_stack, self.env_config.frame_size, self.env_config.frame_size)
        return (first.shape[1],)

    def act(self, obs: np.ndarray, info: dict) -> int:
        return greedy_action(self.model, obs)


def _register() -> None:
    from .baselines import register_controller
    register_controller("checkpoint", lambda arg, cfg: CheckpointController(arg, cfg),
                        usage="checkpoint:PATH")  # PATH: a .pt file or a run directory


_register()
