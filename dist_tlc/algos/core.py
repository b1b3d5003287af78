"""The small interfaces between the process shells and an algorithm (in the spirit of Acme's core.py).

An algorithm is an `ActorCore` (runs inside an actor process next to one environment) and a
`LearnerCore` (runs inside the learner process), plus the facts the shells need about it, kept
in one `Algo` entry of the registry in `dist_tlc.algos`. The shells (`actor.Actor`,
`learner.Learner`) do everything else once for every algorithm: parameters and versions,
heartbeats, episode reports, budgets, evaluation, metrics, checkpoints and faults.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Protocol

import numpy as np
import torch
from torch import nn

if TYPE_CHECKING:  # types only: algorithms never import the transport (zmq) or the env (libsumo)
    from ..config import Config, ModelConfig
    from ..observations import Observation
    from ..transport.messages import Message


class EpisodeStepper(Protocol):
    """What an actor core drives: `actor.EpisodeRunner` (an env stepped across episodes)."""

    obs: np.ndarray | None  # the current observation; None between episodes

    @property
    def at_boundary(self) -> bool: ...
    def ensure_started(self) -> np.ndarray: ...
    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict]: ...


class ActorCore(Protocol):
    """One actor's side of an algorithm."""

    model: nn.Module  # the shell loads published parameters into it

    def collect(self, runner: EpisodeStepper) -> tuple[dict[str, np.ndarray], dict[str, Any], int]:
        """Act for a while; returns (arrays to send, JSON-able stats, decisions made). It stops at
        an episode end, so between two calls the env may be lent (the debug-mode evaluator)."""

    def rejoin(self, runner: EpisodeStepper) -> None:
        """A restarted learner (a new incarnation) is now publishing: drop unsent work that the new
        learner cannot use."""


class LearnerCore(Protocol):
    """The learner's side of an algorithm."""

    model: nn.Module  # what is published, evaluated and checkpointed
    updates: int  # the parameter version
    metric_names: tuple[str, ...]  # metrics.csv columns of metrics()

    def on_message(self, msg: "Message") -> str | None:
        """Take one actor message of the algorithm's kind; a drop reason, or None when used."""

    def update(self) -> bool:
        """One learning step if the core has what it needs; True if the parameters changed."""

    def metrics(self) -> dict[str, float]: ...

    def state_dict(self) -> dict[str, Any]:
        """Everything a checkpoint must hold to resume the core (tensors and plain values)."""

    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def rng_states(self) -> dict[str, str]:
        """The core's own random streams as JSON text (a weights_only checkpoint holds strings)."""

    def set_rng_states(self, states: dict[str, str]) -> None: ...


@dataclass(frozen=True)
class SignalSpecs:
    """The specs of the signals one simulation controls, all an algorithm knows of them (the `specs`
    its cores are made with): the observation each one gets (one shape for all) and which actions
    each may take (K x A, its own greens)."""

    observation: "Observation"
    action_mask: np.ndarray

    @property
    def n_agents(self) -> int:
        return len(self.action_mask)

    @property
    def n_actions(self) -> int:
        return self.action_mask.shape[1]


Signals = SignalSpecs  # the old name, kept for algorithms written against it


ArrayLayout = tuple[str, tuple["int | None", ...], bool]  # (dtype name, shape with None for any length, required)


@dataclass(frozen=True)
class Algo:
    """One registry entry: what the shells and builders need to know of an algorithm."""

    name: str
    message_kind: str  # what its actors send: a kind of transport.messages.KINDS
    # True: a message computed against a learner's parameters is valid only for that learner
    # incarnation and is dropped after a restart (A3C gradients); False: it is data that stays
    # valid (Ape-X transitions are off-policy)
    on_policy: bool
    network: Callable[[nn.Module, int, "ModelConfig"], nn.Module]  # (torso, n_actions, model config) -> net
    # (cfg, model, specs, actor_id, n_actors, seed) -> ActorCore
    make_actor_core: Callable[["Config", nn.Module, SignalSpecs, int, int, int], ActorCore]
    # (cfg, model, specs, device) -> LearnerCore
    make_learner_core: Callable[["Config", nn.Module, SignalSpecs, torch.device], LearnerCore]
    # True: every applied actor message is exactly one parameter update, so sum(contributions) ==
    # updates is a check that no applied work was lost (the soak's); False: updates are learner steps
    message_is_update: bool
    decisions_per_message: Callable[["Config"], int]  # at most; what a killed actor loses
    # memory the learner core allocates as it fills (a replay), beyond the network: (cfg, specs) -> bytes
    learner_memory_bytes: Callable[["Config", SignalSpecs], int] = lambda cfg, specs: 0
    # what one message of message_kind may carry (the learner's transport refuses anything else):
    # (cfg, model, specs) -> ({array name: (dtype name, shape, required)}, bytes of all arrays at
    # most); a None axis is any length. None: no layout known, only the transport's generic caps
    message_arrays: Callable[["Config", nn.Module, SignalSpecs], tuple[dict[str, ArrayLayout], int]] | None = None


def make_adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel where torch has one for the device (4x faster step on CPU here)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=lr)


def masked(scores: torch.Tensor, mask: torch.Tensor | None, fill: float = float("-inf")) -> torch.Tensor:
    """Logits or Q values with the actions a signal does not have set to `fill` (mask None: all
    allowed). -inf for a max or argmax; policy logits take the most negative finite float, so that
    a masked action's probability is exactly 0 and its p log p term 0, not 0 x -inf = NaN."""
    return scores if mask is None else scores.masked_fill(~mask, fill)


LOGIT_MASK = torch.finfo(torch.float32).min


def agent_rows(model: nn.Module, n_agents: int) -> torch.Tensor | None:
    """Each row's signal index for a network that needs it (rows are the signals, in order), else None."""
    from ..models import takes_agent
    return torch.arange(n_agents) if takes_agent(model) else None


def mean_stats(stats: dict[str, Any]) -> dict[str, float]:
    """`loss/<name>` means of a core's recent per-update statistics (name -> deque of floats)."""
    return {f"loss/{k}": float(np.mean(v)) for k, v in stats.items() if v}
