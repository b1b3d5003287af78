"""Networks of Mousavi et al. 2017 and helpers to move their weights/gradients as numpy arrays.

Camera torso (paper, "System Architecture and Hyperparameters"): 4 stacked 128x128 grey frames ->
conv 16@8x8 stride 4 -> ReLU -> conv 32@4x4 stride 2 -> ReLU -> FC 256 -> ReLU.
Shallow baseline (SNN): one hidden layer of 64 ReLU units over a float vector.
Heads: actor-critic (softmax-policy logits + state value V(s)) or Q-values (optionally dueling).
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

__all__ = [
    "PaperCNN",
    "SNNTorso",
    "ActorCritic",
    "QNetwork",
    "build_torso",
    "build_model",
    "as_batch",
    "action_scores",
    "greedy_action",
    "state_to_arrays",
    "load_arrays",
    "grads_to_arrays",
    "assign_grads",
]


class PaperCNN(nn.Module):
    """Convolutional torso over stacked camera frames; output is a 256-d feature vector.

    Input: (B, in_channels, S, S) raw pixel intensities in 0..255 (uint8 normally; any dtype is
    cast to float and divided by 255, so never pass frames that are already scaled to [0, 1]).
    """

    def __init__(self, in_channels: int = 4, input_size: int = 128) -> None:
        super().__init__()
        if input_size < 36:
            raise ValueError(f"input_size must be >= 36, got {input_size}")
        self.in_channels = in_channels
        self.input_size = input_size
        self.input_shape = (in_channels, input_size, input_size)
        self.conv = nn.Sequential(
            nn.Conv2d(in_channels, 16, kernel_size=8, stride=4),
            nn.ReLU(),
            nn.Conv2d(16, 32, kernel_size=4, stride=2),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():  # dummy forward: flatten size depends on input_size (6272 for 128)
            flat = self.conv(torch.zeros(1, in_channels, input_size, input_size)).shape[1]
        self.fc = nn.Sequential(nn.Linear(flat, 256), nn.ReLU())
        self.out_dim = 256

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.dim() != 4 or obs.shape[1:] != (self.in_channels, self.input_size, self.input_size):
            raise ValueError(
                f"obs must be (B, {self.in_channels}, {self.input_size}, {self.input_size}), "
                f"got {tuple(obs.shape)}"
            )
        x = obs.float() / 255.0  # frames travel as uint8 to save bandwidth and replay memory
        return self.fc(self.conv(x))


class SNNTorso(nn.Module):
    """Shallow baseline torso: one hidden layer of `hidden` ReLU units over a float vector
    (halting vehicles per incoming lane followed by the one-hot current phase)."""

    def __init__(self, in_dim: int, hidden: int = 64) -> None:
        super().__init__()
        if in_dim < 1 or hidden < 1:
            raise ValueError(f"in_dim and hidden must be >= 1, got in_dim={in_dim}, hidden={hidden}")
        self.in_dim = in_dim
        self.input_shape = (in_dim,)
        self.net = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU())
        self.out_dim = hidden

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.dim() != 2 or obs.shape[1] != self.in_dim:
            raise ValueError(f"obs must be (B, {self.in_dim}), got {tuple(obs.shape)}")
        return self.net(obs.float())


class SignalEmbedding(nn.Module):
    """A torso shared by every signal of a network, plus a learned vector per signal added to its
    features, so one network can tell signals apart where their phases mean different movements
    (green 2 at one junction is not green 2 at the next). forward(obs, agent): agent (B,) int64
    is the signal index of each row. The vectors start at zero: at first every signal sees the
    shared policy."""

    def __init__(self, torso: nn.Module, n_signals: int) -> None:
        super().__init__()
        self.torso, self.n_signals = torso, int(n_signals)
        self.input_shape, self.out_dim = torso.input_shape, torso.out_dim
        self.signal = nn.Embedding(self.n_signals, torso.out_dim)
        nn.init.zeros_(self.signal.weight)

    def forward(self, obs: torch.Tensor, agent: torch.Tensor | None = None) -> torch.Tensor:
        h = self.torso(obs)
        if agent is None:
            raise ValueError("a network shared by several signals needs each row's signal index (agent)")
        return h + self.signal(agent)


def _features(torso: nn.Module, obs: torch.Tensor, agent: torch.Tensor | None) -> torch.Tensor:
    return torso(obs, agent) if isinstance(torso, SignalEmbedding) else torso(obs)


class ActorCritic(nn.Module):
    """A3C head: forward(obs[, agent]) -> (policy logits (B, n_actions), state value V(s) (B,)).

    The policy pi(a|s) is softmax(logits)."""

    def __init__(self, torso: nn.Module, n_actions: int) -> None:
        super().__init__()
        if n_actions < 1:
            raise ValueError(f"n_actions must be >= 1, got {n_actions}")
        self.torso = torso
        self.n_actions = n_actions
        self.policy = nn.Linear(torso.out_dim, n_actions)
        self.value = nn.Linear(torso.out_dim, 1)

    def forward(self, obs: torch.Tensor, agent: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        h = _features(self.torso, obs, agent)
        return self.policy(h), self.value(h).squeeze(-1)


class QNetwork(nn.Module):
    """DQN head: forward(obs) -> action values Q(s, .) (B, n_actions).

    dueling=True: Q = V(s) + A(s, a) - mean_a A(s, a) (Wang et al. 2016)."""

    def __init__(self, torso: nn.Module, n_actions: int, dueling: bool = False) -> None:
        super().__init__()
        if n_actions < 1:
            raise ValueError(f"n_actions must be >= 1, got {n_actions}")
        self.torso = torso
        self.n_actions = n_actions
        self.dueling = dueling
        if dueling:
            self.value = nn.Linear(torso.out_dim, 1)
            self.advantage = nn.Linear(torso.out_dim, n_actions)
        else:
            self.q = nn.Linear(torso.out_dim, n_actions)

    def forward(self, obs: torch.Tensor, agent: torch.Tensor | None = None) -> torch.Tensor:
        h = _features(self.torso, obs, agent)
        if not self.dueling:
            return self.q(h)
        adv = self.advantage(h)
        # Subtracting the mean advantage makes V and A identifiable.
        return self.value(h) + adv - adv.mean(dim=1, keepdim=True)


class IndependentNetworks(nn.Module):
    """One network per signal (the IDQN-style comparison): forward(obs, agent) routes each row to
    its signal's network; the outputs are those of one network. Same heads and torsos, K times."""

    def __init__(self, nets: list[nn.Module]) -> None:
        super().__init__()
        self.nets = nn.ModuleList(nets)
        self.torso = nets[0].torso  # for input_shape
        self.n_actions = nets[0].n_actions

    def forward(self, obs: torch.Tensor, agent: torch.Tensor | None = None):
        if agent is None:
            raise ValueError("independent networks need each row's signal index (agent)")
        parts = [(k, (agent == k).nonzero(as_tuple=True)[0]) for k in torch.unique(agent).tolist()]
        outs = [(idx, self.nets[k](obs[idx])) for k, idx in parts]
        first = outs[0][1]
        if isinstance(first, tuple):
            return tuple(_scatter(len(obs), [(idx, o[j]) for idx, o in outs]) for j in range(len(first)))
        return _scatter(len(obs), outs)


def _scatter(n: int, parts: list[tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
    out = parts[0][1].new_empty((n, *parts[0][1].shape[1:]))
    for idx, value in parts:
        out[idx] = value
    return out


def build_torso(obs_shape: tuple[int, ...], hidden: int = 64) -> nn.Module:
    """The torso an observation's shape calls for: (stack, S, S) frames -> the paper's CNN;
    a flat (d,) vector -> the shallow network (SNN) with `hidden` units."""
    obs_shape = tuple(int(s) for s in obs_shape)
    if len(obs_shape) == 3:
        if obs_shape[1] != obs_shape[2]:
            raise ValueError(f"frame observations must be (stack, S, S), got {obs_shape}")
        return PaperCNN(in_channels=obs_shape[0], input_size=obs_shape[1])
    if len(obs_shape) == 1:
        return SNNTorso(obs_shape[0], hidden=hidden)
    raise ValueError(f"no torso for observations of shape {obs_shape}: expected (stack, S, S) frames or a flat (d,) vector")


def build_model(
    head: str,
    obs_shape: tuple[int, ...],
    n_actions: int,
    dueling: bool = False,
    hidden: int = 64,
) -> nn.Module:
    """Build a network from plain arguments.

    head: "actor_critic" (A3C) or "q" (DQN; `dueling` allowed only here).
    obs_shape: (stack, S, S) for camera frames, (d,) for vectors (`build_torso`).
    hidden: width of the SNN hidden layer (vector only).
    """
    if head == "actor_critic":
        if dueling:
            raise ValueError("dueling=True only applies to head='q'")
        return ActorCritic(build_torso(obs_shape, hidden), n_actions)
    if head == "q":
        return QNetwork(build_torso(obs_shape, hidden), n_actions, dueling=dueling)
    raise ValueError(f"head must be 'actor_critic' or 'q', got {head!r}")


def takes_agent(model: nn.Module) -> bool:
    """Whether forward needs each row's signal index (a network shared by, or split over, signals)."""
    return isinstance(model, IndependentNetworks) or isinstance(getattr(model, "torso", None), SignalEmbedding)


def input_shape(model: nn.Module) -> tuple[int, ...]:
    """The observation shape a network built here takes."""
    return tuple(model.torso.input_shape)


def as_batch(obs: np.ndarray, device: torch.device | str = "cpu") -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(obs)).unsqueeze(0).to(device)


@torch.no_grad()
def action_scores(model: nn.Module, obs: np.ndarray) -> torch.Tensor:
    """Logits (actor-critic) or Q-values (Q network) for one observation, shape (A,)."""
    out = model(as_batch(obs))
    return (out[0] if isinstance(out, tuple) else out)[0]


def greedy_action(model: nn.Module, obs: np.ndarray) -> int:
    return int(torch.argmax(action_scores(model, obs)).item())


# ---------------------------------------------------------------- wire helpers (dicts of numpy)

def state_to_arrays(model: nn.Module) -> dict[str, np.ndarray]:
    """Parameters and buffers as independent, contiguous float32 numpy copies (safe to send
    while the model keeps training)."""
    return {
        name: np.ascontiguousarray(t.detach().cpu().numpy(), dtype=np.float32).copy()
        for name, t in model.state_dict().items()
    }


def _check_names_shapes(
    what: str, expected: dict[str, tuple[int, ...]], arrays: dict[str, np.ndarray]
) -> None:
    """Raise ValueError naming the first missing/unexpected/mis-shaped entry."""
    for name, shape in expected.items():
        if name not in arrays:
            raise ValueError(f"{what}: missing array {name!r}")
        got = tuple(np.shape(arrays[name]))
        if got != shape:
            raise ValueError(f"{what}: array {name!r} has shape {got}, model expects {shape}")
    for name in arrays:
        if name not in expected:
            raise ValueError(f"{what}: unexpected array {name!r} (not in model)")


def load_arrays(model: nn.Module, arrays: dict[str, np.ndarray]) -> None:
    """Copy arrays from `state_to_arrays` into `model` in place; strict on names and shapes."""
    state = model.state_dict()
    _check_names_shapes("load_arrays", {k: tuple(v.shape) for k, v in state.items()}, arrays)
    with torch.no_grad():
        for name, t in state.items():
            # np.require copies only read-only wire buffers (torch warns on those); copy_ casts.
            t.copy_(torch.from_numpy(np.require(arrays[name], requirements=("C", "W"))))


def grads_to_arrays(model: nn.Module) -> dict[str, np.ndarray]:
    """Gradients of every parameter as float32 numpy copies; zeros where .grad is None
    (e.g. a head unused by this loss), so the receiver always gets the full set."""
    out = {}
    for name, p in model.named_parameters():
        g = p.grad
        out[name] = (
            np.zeros(tuple(p.shape), dtype=np.float32)
            if g is None
            else np.ascontiguousarray(g.detach().cpu().numpy(), dtype=np.float32).copy()
        )
    return out


def assign_grads(model: nn.Module, arrays: dict[str, np.ndarray]) -> None:
    """Set each parameter's .grad to the given array (replacing, not accumulating); strict."""
    params = dict(model.named_parameters())
    _check_names_shapes("assign_grads", {k: tuple(p.shape) for k, p in params.items()}, arrays)
    for name, p in params.items():
        p.grad = torch.as_tensor(np.array(arrays[name]), dtype=p.dtype, device=p.device)
