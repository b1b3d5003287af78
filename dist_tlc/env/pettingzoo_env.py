"""A PettingZoo `ParallelEnv` over NetworkEnv: dicts keyed by traffic-light id, for other libraries.

    from dist_tlc.config import load_config
    from dist_tlc.env.pettingzoo_env import parallel_env
    env = parallel_env(load_config("configs/grid4x4_baselines.toml"))
    obs, infos = env.reset(seed=0)
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step({a: env.action_space(a).sample() for a in env.agents})

Every agent's observation space is the network's (frames, or vectors padded to the network's
most lanes and greens); its action space is Discrete(its own number of greens). Episodes end for
all agents together (truncation at the episode's end time). Several envs in one process work: the
first runs on libsumo, any made while it is open over TraCI, slower (docs/python_api.md).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.spaces import Box, Discrete
from pettingzoo import ParallelEnv

from ..config import Config
from .network_env import NetworkEnv, make_network_env


def parallel_env(cfg: Config, program: str = "agent") -> "NetworkParallelEnv":
    return NetworkParallelEnv(make_network_env(cfg, program=program))


class NetworkParallelEnv(ParallelEnv):
    metadata = {"name": "dist_tlc_network_v0", "render_modes": ["rgb_array"], "is_parallelizable": True}

    def __init__(self, network: NetworkEnv):
        self.network = network
        self.possible_agents = list(network.agents)
        self.agents: list[str] = []
        space = network.observation_space
        self._obs_space = Box(space.low, space.high, space.shape, space.dtype)
        greens = network.action_mask.sum(axis=1)
        self._act_spaces = {a: Discrete(int(n)) for a, n in zip(self.possible_agents, greens)}
        self.render_mode = "rgb_array"

    def observation_space(self, agent: str) -> Box:
        return self._obs_space

    def action_space(self, agent: str) -> Discrete:
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        obs, info = self.network.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        return self._by_agent(obs), self._infos(info)

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step() needs an action for every live agent; missing {missing[:5]}")
        obs, rewards, terminated, truncated, info = self.network.step(
            np.array([int(actions[a]) for a in self.possible_agents], np.int64))
        out = (self._by_agent(obs), {a: float(r) for a, r in zip(self.possible_agents, rewards)},
               {a: bool(terminated) for a in self.possible_agents}, {a: bool(truncated) for a in self.possible_agents},
               self._infos(info))
        if terminated or truncated:
            self.agents = []
        return out

    def _by_agent(self, batched: np.ndarray) -> dict[str, np.ndarray]:
        return {a: batched[k] for k, a in enumerate(self.possible_agents)}

    def _infos(self, info: dict) -> dict[str, dict]:
        """Per agent: its own entries of the batched info (the network's episode metrics go to every agent)."""
        out: dict[str, dict] = {}
        for k, a in enumerate(self.possible_agents):
            d: dict[str, Any] = {}
            for key, v in info.items():
                if key == "action_mask":  # over the agent's own action space, as PettingZoo samples with it
                    d[key] = v[k, : self._act_spaces[a].n].astype(np.int8)
                elif isinstance(v, np.ndarray) and v.shape[:1] == (len(self.possible_agents),):
                    d[key] = v[k]
                elif key == "episode_metrics":
                    d["network_metrics"] = {m: x for m, x in v.items() if m != "signals"}
                    d["signal_metrics"] = v["signals"][k]
                else:
                    d[key] = v
            out[a] = d
        return out

    def render(self) -> np.ndarray:
        """The first agent's camera frame (NetworkEnv.render(k) gives any agent's)."""
        return self.network.render(0)

    def close(self) -> None:
        self.network.close()
