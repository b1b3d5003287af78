"""What an agent sees at each decision: observation plug-ins and the registry that names them.

An `Observation` owns everything the rest of the system needs to know about one kind of
observation: its shape, dtype and space; how one frame is made from the signal's measurements;
and how frames are stacked, including the rule at a reset (the first frame fills the whole
stack). The env calls `reset`/`step`; replay and the Ape-X actor read `stack`, `frame_shape` and
`dtype` and use the same `FrameStack` rule for their frame references, so the two can never
disagree. It is built from shapes alone (no simulator), so the learner knows its input without
starting SUMO.

Pure numpy (the camera adds cv2). To add one (sumo-rl's `ObservationFunction` in spirit):

    @register_observation("density")
    class Density(Observation):
        dtype = np.float32
        def frame_shape_for(self) -> tuple[int, ...]:
            return (self.n_lanes,)
        def frame(self, view: SignalView) -> np.ndarray:
            return view.counts.astype(np.float32) / 20.0

then `env.observation = "density"`. A 1-D observation gets the fully connected torso, a
(stack, H, W) one the paper's CNN (`models.build_torso`).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Generic, TypeVar

import numpy as np

from .env.spaces import Box

T = TypeVar("T")


class FrameStack(deque, Generic[T]):
    """The newest `n` items, oldest first. `restart(first)` fills all n slots with `first`: what an
    observation shows at a reset, and what the Ape-X actor's frame references repeat."""

    def __init__(self, n: int):
        super().__init__(maxlen=n)

    def restart(self, first: T) -> None:
        self.clear()
        self.extend([first] * self.maxlen)


@dataclass
class SignalView:
    """What an observation may read of one signal at a decision (the env fills it)."""

    halting: np.ndarray  # halting vehicles per incoming lane, in the env's `incoming` order
    counts: np.ndarray  # vehicles per incoming lane, same order
    green: int  # index of the green shown (or being switched to), in program order
    n_actions: int
    render: Callable[[], np.ndarray]  # the camera frame of the junction now (uint8, S x S)
    # what max-pressure reads: per green of the signal, vehicles in minus out over the movements it
    # serves (NetworkEnv.action_pressures' row, unpadded); None where the env does not provide it
    pressures: np.ndarray | None = None
    elapsed: float = 0.0  # seconds the current green has been shown (under SUMO's programs: since it last changed, in decisions)
    can_switch: bool = True  # min green is over and no yellow is running: a request would be served
    pending: float = 0.0  # vehicles that cannot enter the network and would reach this signal first


class Observation:
    """Base class: a frame per decision, stacked `stack` deep when `stacked`.

    stacked=True: the observation is (stack, *frame_shape), newest frame last (the camera, even
    with stack 1); stacked=False: the observation is one frame (the vector)."""

    name = ""
    dtype: Any = np.float32
    stacked = False
    uses_camera = False  # True: frame() calls view.render(), so the env keeps a camera per signal
    low, high = 0.0, np.inf

    def __init__(self, env_cfg: Any, n_lanes: int, n_actions: int):
        self.cfg, self.n_lanes, self.n_actions = env_cfg, int(n_lanes), int(n_actions)
        self.stack = int(env_cfg.frame_stack) if self.stacked else 1
        self.frame_shape = tuple(int(s) for s in self.frame_shape_for())
        self.shape = (self.stack, *self.frame_shape) if self.stacked else self.frame_shape
        self._stack = np.zeros(self.shape, self.dtype)

    # ------------------------------------------------------------- what a plug-in writes
    def frame_shape_for(self) -> tuple[int, ...]:
        raise NotImplementedError

    def frame(self, view: SignalView) -> np.ndarray:
        raise NotImplementedError

    # ------------------------------------------------------------- shared
    def space(self) -> Box:
        return Box(self.low, self.high, self.shape, self.dtype)

    def reset(self, view: SignalView, out: np.ndarray | None = None) -> np.ndarray:
        """The first observation of an episode: its first frame fills the whole stack. With `out`
        (a slot of a batch), written there and returned."""
        frame = self.frame(view)
        if self.stacked:
            self._stack = np.repeat(frame[None], self.stack, axis=0)
            frame = self._stack
        if out is None:
            return frame.copy() if self.stacked else frame
        out[...] = frame
        return out

    def step(self, view: SignalView, out: np.ndarray | None = None) -> np.ndarray:
        """The newest frame pushed in, the oldest dropped; a copy (callers keep observations), or
        written into `out`."""
        frame = self.frame(view)
        if self.stacked:
            self._stack[:-1] = self._stack[1:]
            self._stack[-1] = frame
            frame = self._stack
        if out is None:
            return frame.copy() if self.stacked else frame
        out[...] = frame
        return out

    def newest_frame(self, obs: np.ndarray) -> np.ndarray:
        """The frame an observation added last (what an Ape-X actor sends once)."""
        return obs[-1] if self.stacked else obs

    def frames_in(self, obs: np.ndarray) -> list[np.ndarray]:
        """Every frame of an observation, oldest first."""
        return list(obs) if self.stacked else [obs]


OBSERVATIONS: dict[str, type[Observation]] = {}


def register_observation(name: str) -> Callable[[type[Observation]], type[Observation]]:
    """Class decorator: make `env.observation = name` build this class."""
    def add(cls: type[Observation]) -> type[Observation]:
        if name in OBSERVATIONS:
            raise ValueError(f"observation {name!r} is already registered")
        cls.name = name
        OBSERVATIONS[name] = cls
        return cls
    return add


def observation_class(name: str) -> type[Observation]:
    try:
        return OBSERVATIONS[name]
    except KeyError:
        raise ValueError(f"env.observation = {name!r}; expected one of {sorted(OBSERVATIONS)}") from None


def make_observation(env_cfg: Any, n_lanes: int, n_actions: int) -> Observation:
    return observation_class(env_cfg.observation)(env_cfg, n_lanes, n_actions)


@register_observation("camera")
class CameraObservation(Observation):
    """The paper's input: the last `frame_stack` top-down gray frames of the junction (uint8)."""

    dtype = np.uint8
    stacked = True
    uses_camera = True
    low, high = 0, 255

    def frame_shape_for(self) -> tuple[int, ...]:
        return (self.cfg.frame_size, self.cfg.frame_size)

    def frame(self, view: SignalView) -> np.ndarray:
        return view.render()


@register_observation("vector")
class QueueVectorObservation(Observation):
    """The paper's SNN input: halting vehicles per incoming lane, then the one-hot current green.
    In a network every signal's vector has the network's most lanes and greens; a signal with fewer
    leaves the rest of its lane part at 0."""

    def frame_shape_for(self) -> tuple[int, ...]:
        return (self.n_lanes + self.n_actions,)

    def frame(self, view: SignalView) -> np.ndarray:
        out = np.zeros(self.n_lanes + self.n_actions, np.float32)
        out[: len(view.halting)] = view.halting
        out[self.n_lanes + view.green] = 1.0
        return out


@register_observation("traffic")
class TrafficVectorObservation(Observation):
    """What the classical controllers read, as one vector per signal: halting vehicles and all vehicles
    per incoming lane (/20), each green's pressure (vehicles in - out over its movements, /20: what
    max-pressure maximises), the one-hot current green, the seconds it has been shown (/60, capped
    at 2), whether a switch would be served now (min green over, no yellow), and the vehicles that
    cannot enter the network whose way leads here first (/20, capped at 5: the spill-back no
    approach shows). Padded like the vector to the network's most lanes and greens. A policy that
    sees this can imitate max-pressure closely (warm_start), and sees what a 100 m camera cannot:
    long approaches and entries that are full."""

    uses_pending = True

    def frame_shape_for(self) -> tuple[int, ...]:
        return (2 * self.n_lanes + 2 * self.n_actions + 3,)

    def frame(self, view: SignalView) -> np.ndarray:
        L, A = self.n_lanes, self.n_actions
        out = np.zeros(2 * L + 2 * A + 3, np.float32)
        out[: len(view.halting)] = view.halting / 20.0
        out[L: L + len(view.counts)] = view.counts / 20.0
        if view.pressures is not None:
            out[2 * L: 2 * L + len(view.pressures)] = view.pressures / 20.0
        out[2 * L + A + view.green] = 1.0
        out[-3] = min(view.elapsed / 60.0, 2.0)
        out[-2] = float(view.can_switch)
        out[-1] = min(view.pending / 20.0, 5.0)
        return out
