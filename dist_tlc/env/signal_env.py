"""SignalEnv: one signal of a network as a Gymnasium single-agent env (`gymnasium.Env`).

It is a `NetworkEnv` with one agent, seen without the agent axis: `reset(seed=, options=) ->
(obs, info)`, `step(action) -> (obs, reward, terminated, truncated, info)` with a scalar reward
and action. There is no second simulation code path: every measurement, metric and rule is
NetworkEnv's; the trainer and evaluation drive the NetworkEnv itself (`network`). The episode's
metrics are in `info["episode_metrics"]` at its last step (not `info["episode"]`, which
Gymnasium's RecordEpisodeStatistics and SB3's Monitor write). An unseeded first reset draws its
scenario seed from the OS's entropy, so parallel copies of the env see different traffic.
Registered ids: `dist_tlc/Paper-v0`, `dist_tlc/Junction-v0` (env/gym.py).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from ..config import Config, EnvConfig
from ..scenario import Scenario, load_scenario
from .errors import SimulationError
from .network_env import PROGRAMS, NetworkEnv

__all__ = ["SignalEnv", "make_signal_env", "make_env", "SimulationError", "PROGRAMS"]


def make_signal_env(cfg: Config, program: str = "agent", workdir: Path | None = None,
                    render_mode: str | None = None) -> "SignalEnv":
    """The SignalEnv of the configured scenario (one controlled signal); make_network_env: every one."""
    return SignalEnv(load_scenario(cfg.scenario), cfg.env, program, workdir, render_mode=render_mode)


make_env = make_signal_env  # the old name, kept for users' code


SEED_RANGE = 1_000_000  # an unseeded first reset draws its scenario seed below this (the default train.eval_seed)


class SignalEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, scenario: Scenario, env_cfg: EnvConfig, program: str = "agent", workdir: Path | None = None,
                 render_mode: str | None = None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}; SignalEnv renders 'rgb_array' (the camera picture)")
        self.render_mode = render_mode
        if len(scenario.tls_ids) != 1:
            raise ValueError(f"SignalEnv runs one signal; the scenario controls {len(scenario.tls_ids)} "
                             f"({', '.join(scenario.tls_ids[:5])}{' ...' if len(scenario.tls_ids) > 5 else ''}): "
                             "use NetworkEnv (env.network_env), or set scenario.tls_id")
        self.network = NetworkEnv(scenario, env_cfg, program, workdir)
        net = self.network
        self.scenario, self.cfg, self.program = scenario, env_cfg, program
        self.observation = net.observations[0]
        self.observation_space = net.observation_space
        self.action_space = net.action_space
        self.n_actions = net.n_actions
        sig = net.signals[0]
        self.tls_id, self.greens, self.incoming, self.outgoing = sig.tls_id, sig.greens, sig.incoming, sig.outgoing
        self.center, self.link_in = sig.center, sig.link_in
        self.episode_seconds = net.episode_seconds

    @property
    def camera(self):
        return self.network.signals[0].camera

    @property
    def seed(self) -> int:
        return self.network.seed

    @property
    def workdir(self) -> Path:
        return self.network.workdir

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """seed: the scenario seed of this episode (SUMO's seed and the drawn demand); None: the next
        one after the last, or for the first reset one drawn from the OS's entropy."""
        super().reset(seed=seed)
        if seed is None and not getattr(self, "_seeded", False):
            seed = int(np.random.SeedSequence().entropy % SEED_RANGE)
        self._seeded = True
        obs, info = self.network.reset(seed, options)
        return obs[0], _one(info)

    def step(self, action: int | None) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, r, term, trunc, info = self.network.step(None if action is None else np.array([int(action)]))
        return obs[0], float(r[0]), term, trunc, _one(info)

    def render(self) -> np.ndarray:
        """The camera picture of the junction now, as an (S, S, 3) uint8 RGB image (gray levels)."""
        return np.repeat(self.network.render(0)[:, :, None], 3, axis=2)

    def close(self) -> None:
        self.network.close()

    def __enter__(self) -> "SignalEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _one(info: dict[str, Any]) -> dict[str, Any]:
    """The batched info of a one-agent NetworkEnv without the agent axis."""
    out = {}
    for k, v in info.items():
        if k in ("sim_time", "seed", "episode_metrics", "sim_error"):
            out[k] = v
        elif k == "action_mask":
            continue
        elif isinstance(v, np.ndarray):
            out[k] = v[0].item() if v.ndim == 1 else v[0]
        else:
            out[k] = v
    return out
