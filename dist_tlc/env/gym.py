"""Gymnasium registration: `gymnasium.make("dist_tlc/Paper-v0")` and `gymnasium.make("dist_tlc/Junction-v0",
sumocfg="my.sumocfg")` build a SignalEnv (one signal, camera frames by default).

Registered on `import dist_tlc` (so `gymnasium.make("dist_tlc:dist_tlc/Paper-v0")` works without it),
or by `register_envs()`. Keyword arguments of both ids (all optional):
    observation ("camera" | "vector"), reward (a name of env.rewards.REWARDS), episode_seconds,
    render_mode ("rgb_array"), and any config key as "section.key" in `overrides`;
Junction-v0 also: sumocfg, or net_file + route_file, and tls_id (for a network with several signals).
"""
from __future__ import annotations

from typing import Any

import gymnasium

PAPER_ID = "dist_tlc/Paper-v0"
JUNCTION_ID = "dist_tlc/Junction-v0"


def _make(scenario: dict[str, Any], observation: str, reward: str, episode_seconds: int | None,
          render_mode: str | None, overrides: dict[str, Any] | None):
    from ..config import load_config
    from .signal_env import make_signal_env
    values = {f"scenario.{k}": v for k, v in scenario.items()}
    values.update({"env.observation": observation, "env.reward": reward})
    if episode_seconds is not None:
        values["scenario.episode_seconds"] = episode_seconds
    values.update(overrides or {})
    return make_signal_env(load_config(None, values), render_mode=render_mode)


def make_paper(observation: str = "camera", reward: str = "wait_added", episode_seconds: int | None = None,
               render_mode: str | None = None, overrides: dict[str, Any] | None = None):
    """The paper's intersection (Mousavi et al. 2017), demand drawn per seed."""
    return _make({"kind": "paper"}, observation, reward, episode_seconds, render_mode, overrides)


def make_junction(sumocfg: str = "", net_file: str = "", route_file: str = "", tls_id: str = "",
                  observation: str = "camera", reward: str = "wait_added", episode_seconds: int | None = None,
                  render_mode: str | None = None, overrides: dict[str, Any] | None = None):
    """One signal of a user's SUMO network (paths as given; relative ones against the working directory)."""
    from pathlib import Path
    files = {k: str(Path(v).resolve()) for k, v in (("sumocfg", sumocfg), ("net_file", net_file),
                                                   ("route_file", route_file)) if v}
    return _make({"kind": "files", **files, "tls_id": tls_id}, observation, reward, episode_seconds, render_mode,
                 overrides)


def register_envs() -> None:
    """Register the ids with Gymnasium (idempotent)."""
    for env_id, entry in ((PAPER_ID, "dist_tlc.env.gym:make_paper"), (JUNCTION_ID, "dist_tlc.env.gym:make_junction")):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry, disable_env_checker=False)
