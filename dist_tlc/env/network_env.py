"""NetworkEnv: the controlled signals of one SUMO network as agents of one SUMO simulation.

The first env of a process runs on libsumo (one simulation per process); an env made while it is
open runs its own `sumo` over TraCI, slower, with the same episodes (docs/design.md). All agents
decide together every `delta_t` simulated seconds; each has its own phase machine (yellow on a
switch, min green, optional max green and max red), observation, reward and action mask over a
common padded action count. Signals the scenario does not control keep their own programs.

This module is the step loop; each of its parts can be read and tested alone:
- session.py: the SUMO session (which backend, SUMO's arguments, start / load / close);
- network_read.py: the lanes and the controlled signals, read from SUMO once;
- topology.py: the matrices over the signals' lanes (per-agent sums, demand, pressures);
- measurements.py: the subscriptions and their reads, each second and at each decision (batched:
  the cost per decision does not grow as Python loops over agents x vehicles), and the vehicles
  waiting to enter;
- reads.py: what a decision's vehicle read counts (per lane, per agent; max_red by lane's progress);
- frames.py: each signal's camera, and the decision's vehicles as the cameras draw them;
- control.py: who drives the signals (the agents' actions, or SUMO's programs) and what each shows;
- phases.py: each signal's phase machine, and the actuated program's XML;
- rewards.py: each agent's reward of its measures and the shaping (pending, scale, neighbours);
- metrics.py: the episode's tally and its metrics, from SUMO's end-of-episode statistics.
The signal states are written only when they change.

`step(actions)` takes an int array (K,) and returns arrays batched over agents: observations
(K, *obs_shape), rewards (K,), one terminated and one truncated flag (episodes end for all
agents together), and an info dict of per-agent arrays (docs/design.md, "Network environment").
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Camera
from ..config import Config, EnvConfig
from ..observations import Observation, SignalView, make_observation, observation_class
from ..scenario import Scenario, load_scenario
from . import session
from .control import PROGRAMS, SignalControl, actuated_file
from .errors import SimulationError
from .frames import make_camera
from .measurements import Measurements
from .metrics import EpisodeTally, episode_metrics, read_end
from .network_read import read_lanes, read_signals
from .rewards import agent_rewards, shape
from .session import SUMO_ERRORS as _SUMO_ERRORS, Session, sumo_args, use_traci
from .spaces import Box, Discrete
from .topology import Topology, TrafficLight, link_neighbours

# the session's state, read here by tests and older code: network_env.libsumo is the slot's handle
# (traci after use_traci), _owner the session holding it, _said_traci the one fallback line said
_SESSION_STATE = ("libsumo", "_owner", "_started", "_binary", "_said_traci")


def __getattr__(name: str) -> Any:
    if name in _SESSION_STATE:
        return getattr(session, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_network_env(cfg: Config, program: str = "agent", workdir: Path | None = None,
                     sumo_log_dir: Path | None = None, tripinfo_dir: Path | None = None) -> "NetworkEnv":
    return NetworkEnv(load_scenario(cfg.scenario), cfg.env, program, workdir, sumo_log_dir, tripinfo_dir)


class NetworkEnv:
    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, scenario: Scenario, env_cfg: EnvConfig, program: str = "agent", workdir: Path | None = None,
                 sumo_log_dir: Path | None = None, tripinfo_dir: Path | None = None):
        if program not in PROGRAMS:
            raise ValueError(f"program {program!r}; expected one of {PROGRAMS}")
        # this env's own handle on SUMO (session.py): libsumo (traci after use_traci) for the first env
        # of the process, else a TraCI connection to a SUMO of its own (made by the first _start);
        # self._sumo is the session's handle, read on every call to SUMO
        self._session = Session(scenario.net_file.name, isolated=env_cfg.engine == "isolated")
        self._sumo: Any = self._session.sumo
        self.scenario, self.cfg, self.program = scenario, env_cfg, program
        self.begin, self.end = scenario.begin, scenario.end
        self.episode_seconds = int(round(self.end - self.begin))
        self._own_workdir = workdir is None
        self.workdir = Path(workdir or tempfile.mkdtemp(prefix="dist_tlc_env_"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        # where SUMO's messages of each episode go, warnings included (seed<N>.log: why a vehicle
        # teleported, emergency braking); None: warnings off, the log in the workdir. Resolved: an
        # isolated engine's SUMO runs in another working directory
        self.sumo_log_dir = None if sumo_log_dir is None else Path(sumo_log_dir).resolve()
        if self.sumo_log_dir is not None:
            self.sumo_log_dir.mkdir(parents=True, exist_ok=True)
        # SUMO's tripinfo of each episode (seed<N>.xml, vehicles still running at the end included);
        # None: none written (a tripinfo device costs about a quarter of a step)
        self.tripinfo_dir = None if tripinfo_dir is None else Path(tripinfo_dir).resolve()
        if self.tripinfo_dir is not None:
            self.tripinfo_dir.mkdir(parents=True, exist_ok=True)
        self._next_seed = 0
        self._closed = False
        self.seed = 0
        try:
            self._start(seed=0, network_load=True)  # reads the network (network.log); no episode of seed 0 yet
            self._read_static()
        except BaseException:
            self.close()
            raise

    # ---------------------------------------------------------------- simulator lifecycle
    def _sumo_args(self, seed: int, network_load: bool = False) -> list[str]:
        """SUMO's arguments for the episode of `seed` (session.sumo_args); network_load: the load that
        only reads the network (at construction, and at close with a sumo_log_dir)."""
        return sumo_args(self.scenario, self.cfg, seed, self.workdir, sumo_log_dir=self.sumo_log_dir,
                         tripinfo_dir=self.tripinfo_dir, network_load=network_load,
                         n_rngs=getattr(self, "_n_rngs", 0),  # one random stream per lane: see _read_static
                         additional=actuated_file(self.workdir, self.scenario, self.cfg)
                         if self.program == "actuated" else None)

    def _files(self) -> str:
        """The scenario's files, as an error message names them."""
        sc = self.scenario
        routes = "routes drawn per seed" if sc.generated is not None else ", ".join(map(str, sc.route_files))
        return f"network {sc.net_file} with {routes}"

    def _start(self, seed: int, network_load: bool = False) -> None:
        try:
            self._session.load(self._sumo_args(seed, network_load), self.workdir, self._files())
        finally:
            self._sumo = self._session.sumo

    def _read_static(self) -> None:
        self.agents: list[str] = list(self.scenario.tls_ids)
        self._lane_shapes, self._lane_widths, edge_lanes = read_lanes(self._sumo)  # network_read.py
        # Same seed, same episode. A vehicle draws its randomness (driver imperfection, lane-change
        # and insertion choices) from its lane's generator, lane i using generator i mod --thread-rngs
        # (64 by default). Lanes that share a generator interleave their draws in the order SUMO
        # visits its active lanes, and that order follows where the lanes sit in memory: on a network
        # of more than 64 lanes (internal lanes count) an episode then depends on the process's memory
        # layout (address randomisation, PYTHONHASHSEED, what ran before). One generator per lane
        # makes each lane's stream its own (docs/design.md, "Same seed, same result").
        self._n_rngs = len(self._lane_shapes)
        uses_camera = observation_class(self.cfg.observation).uses_camera  # else cameras built on a first render()
        self.signals: list[TrafficLight] = read_signals(self._sumo, self.agents, self.cfg,
                                                        self._camera if uses_camera else None)
        self.n_agents = len(self.signals)
        self.n_actions = max(s.n_greens for s in self.signals)
        self.action_mask = np.zeros((self.n_agents, self.n_actions), bool)
        for k, s in enumerate(self.signals):
            self.action_mask[k, : s.n_greens] = True
        link_neighbours(self.signals)
        # one table of every lane an agent reads; per-agent sums are matrix products over it (topology.py)
        topo = self._topology = Topology(self.signals, edge_lanes)
        self.lanes, self._in_idx = topo.lanes, topo.in_idx
        self._in_matrix, self._out_matrix = topo.in_matrix, topo.out_matrix
        # what is read from SUMO each second and at each decision (measurements.py); frames need the
        # vehicles' geometry: always for a camera observation, else once render() asked
        self._lane_rule = self.program == "agent" and bool(self.cfg.max_red) and self.cfg.max_red_by == "lane"
        junctions = [j for s in self.signals for j in s.junctions]
        self._measure = Measurements(self._sumo, topo, self._lane_shapes, junctions, self.cfg.delta_t, uses_camera,
                                     self._lane_rule)
        self._control = SignalControl(self.signals, self.program, self.cfg, self._in_idx, self._lane_rule)
        self._sees_pending = bool(getattr(observation_class(self.cfg.observation), "uses_pending", False))
        n_lanes = max(len(s.incoming) for s in self.signals)
        self.observations: list[Observation] = [make_observation(self.cfg, n_lanes, self.n_actions)
                                                for _ in self.signals]
        self.observation_space = self.observations[0].space()
        self.action_space = Discrete(self.n_actions)

    def _camera(self, sig: TrafficLight) -> Camera:
        """The signal's camera: lanes within its view, the junction polygons, a stop bar per link."""
        return make_camera(self._sumo, sig, self._lane_shapes, self._lane_widths, self.cfg)  # frames.py

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if (self.sumo_log_dir is not None or self.tripinfo_dir is not None) and self._session.holds_libsumo:
            # SUMO writes an episode's log (and tripinfo) out when the next one loads: load the network
            # once more so that the last episode's seed<N>.log / seed<N>.xml is complete
            try:
                self._start(seed=0, network_load=True)
            except SimulationError:
                pass
        self._session.close()  # frees libsumo for the next env made, or ends its own SUMO (writing its log)
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __getstate__(self) -> dict[str, Any]:
        """A copy for another process (a vector env's get_attr): its attributes, not its simulation
        (the libsumo module or a TraCI connection cannot travel; the copy cannot step)."""
        state = self.__dict__.copy()
        state["_sumo"] = None
        return state

    def __enter__(self) -> "NetworkEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---------------------------------------------------------------- the batched API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if self._closed:
            raise RuntimeError("reset() on a closed env")
        seed = self._next_seed if seed is None else int(seed)
        self._next_seed = seed + 1
        self.seed = seed
        self._start(seed)
        K = self.n_agents
        try:
            self._control.start(self._sumo)  # control.py
            self._measure.subscribe(self._sumo)
            self._sumo.simulationStep()  # the first second: subscriptions now hold values
        except _SUMO_ERRORS as e:
            raise SimulationError(f"SUMO failed at the start of an episode (seed {seed}) of {self._files()}: "
                                  f"{e or type(e).__name__}") from e
        self._control.started(self._sumo)
        self._measure.reset()
        self._pending_now = np.zeros(self.n_agents)  # vehicles waiting to enter, by the first signal on their way
        self._tally = EpisodeTally(K, self.n_actions)  # the episode's metrics, decision by decision (metrics.py)
        self._measure.read_lanes(self._sumo)
        self._measure.read_vehicles(self._sumo, self._tally.seen)
        greens = self._control.greens()
        self._pressures_now = self.action_pressures()  # once a decision: the observations' and info's
        # which greens have a halting vehicle now: what the next step's phase request reads (info shows it)
        self._demand_now = self._demand()
        obs = self._new_batch()
        for k, o in enumerate(self.observations):
            o.reset(self._view(k, greens[k]), out=obs[k])
        return obs, self._info(greens, np.zeros(K, bool), np.zeros(K), np.zeros(K, bool))

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        m = self._measure
        # with the demand of the last decision (what its info showed) and, for max_red by lane, each
        # lane's halting and progress then
        switched, forced = self._control.request(actions, self._demand_now, m.halting_at_decision, m.lane_moved)
        prev = m.delay
        seconds, sim_error = self._simulate()
        wait_added = m.wait_added(seconds)  # halting each second, per agent
        self._tally.add_seconds(wait_added, seconds)
        r = self._rewards(prev, wait_added)
        switched, greens = self._control.decided(switched)  # under SUMO's programs: changes of the green shown
        self._tally.add_decision(r, switched, forced, greens)
        self._pressures_now = self.action_pressures()  # once a decision: the observations' and info's
        # which greens have a halting vehicle now: what the next step's phase request reads (info shows it)
        self._demand_now = self._demand()
        obs = self._new_batch()
        for k, o in enumerate(self.observations):  # each writes its observation into its slot: one copy
            o.step(self._view(k, greens[k]), out=obs[k])
        truncated = bool(sim_error) or self._sumo.simulation.getTime() >= self.end
        info = self._info(greens, switched, wait_added, forced)
        if sim_error:
            info["sim_error"] = sim_error
        if truncated:
            info["episode_metrics"] = self._episode_metrics()
        return obs, r, False, truncated, info

    def _simulate(self) -> tuple[int, str]:
        """delta_t simulated seconds: the signal states written when they change, halting each second
        read, and at the end the decision's vehicle read. Returns the seconds simulated and, when
        SUMO failed, its error (the episode ends there; the actor lives on)."""
        last = self.cfg.delta_t - 1
        seconds = 0
        try:
            for second in range(self.cfg.delta_t):
                if second == last:  # the episode ends after this second: its metrics need more
                    self._measure.subscribe_vehicles(self._sumo, final=self._sumo.simulation.getTime() + 1 >= self.end)
                self._control.show(self._sumo)
                self._sumo.simulationStep()
                self._control.advance(self._sumo)
                self._measure.read_lanes(self._sumo, second)
                seconds += 1
            self._measure.read_vehicles(self._sumo, self._tally.seen)
            self._control.read_shown(self._sumo)
        except _SUMO_ERRORS as e:  # end the episode, keep the actor alive
            return seconds, str(e) or type(e).__name__
        return seconds, ""

    def _rewards(self, prev_delay: np.ndarray, wait_added: np.ndarray) -> np.ndarray:
        """The agents' rewards of the step (rewards.py), with the pending vehicles read when a weight
        or the observation needs them."""
        m = self._measure
        queue_now = self._in_matrix @ m.halting_at_decision  # halting at the decision (the queue reward)
        pressure = self._in_matrix @ m.counts - self._out_matrix @ m.counts
        r = agent_rewards(self.cfg.reward, m.delay, prev_delay, queue_now, wait_added, pressure)
        # spill-back past the network's edge: vehicles that cannot get in, by the first signal on their way
        self._pending_now = (m.pending_per_agent(self._sumo) if self.cfg.pending_weight or self._sees_pending
                             else np.zeros(self.n_agents))
        return shape(r, self._pending_now, [s.neighbours for s in self.signals], self.cfg.pending_weight,
                     self.cfg.reward_scale, self.cfg.neighbour_reward_weight)

    def _new_batch(self) -> np.ndarray:
        o = self.observations[0]
        return np.empty((self.n_agents, *o.shape), o.dtype)

    # ---------------------------------------------------------------- what the agents see
    def _first_signal(self, route: tuple[str, ...]) -> int:
        """The first controlled signal on a route (-1: none; Measurements.first_signal)."""
        return self._measure.first_signal(self._sumo, route)

    def _demand(self) -> np.ndarray:
        """(K, A) bool: which greens of each agent have a halting vehicle on one of their lanes now."""
        return self._topology.demand(self._measure.halting_at_decision, self.n_actions)  # halting at the decision

    def action_pressures(self) -> np.ndarray:
        """(K, A): per agent and green, the movement-based pressure (vehicles in - out); -inf where masked."""
        return self._topology.pressures(self._measure.counts, self.n_actions)

    def render(self, agent: int = 0) -> np.ndarray:
        """The camera frame of one agent's junction now."""
        sig = self.signals[agent]
        if sig.camera is None:
            sig.camera = self._camera(sig)
        m = self._measure
        geometry = m.geometry if m.geometry is not None else m.read_geometry_now(self._sumo)
        return geometry.frame(sig.camera, sig.center, self._control.shown[agent], self.cfg.fov_m)  # frames.py

    def _view(self, k: int, green: int) -> SignalView:
        """Agent k's measurements at this decision, as observations read them."""
        idx = self._in_idx[k]
        return SignalView(self._measure.halting_at_decision[idx],  # halting at the decision
                          self._measure.counts[idx], int(green), self.n_actions, lambda: self.render(k),
                          pressures=self._pressures_now[k, : self.signals[k].n_greens],
                          elapsed=self._control.elapsed(k), can_switch=self._control.can_switch(k),
                          pending=float(self._pending_now[k]))

    def _info(self, greens: np.ndarray, switched: np.ndarray, wait_added: np.ndarray,
              forced: np.ndarray) -> dict[str, Any]:
        """The step's info: reads the env's state, writes none of it (the next step must not depend on it)."""
        return {"sim_time": self._sumo.simulation.getTime(),
                "queue": (self._in_matrix @ self._measure.halting_at_decision).astype(np.int64),  # at the decision
                "delay": self._measure.delay.copy(), "wait_added": wait_added, "green": greens,
                "switched": switched, "forced": forced, "demand": self._demand_now,
                "action_pressures": self._pressures_now,
                "action_mask": self.action_mask, "seed": self.seed}

    def _episode_metrics(self) -> dict[str, Any]:
        """Per-episode metrics (docs/design.md, Definitions; metrics.py), network-wide, plus one dict per
        signal: the tally of its decisions and SUMO's statistics now, with the last read's vehicles."""
        return episode_metrics(self._tally, read_end(self._sumo, self._measure.veh), self.agents,
                               [s.n_greens for s in self.signals], self.begin, self.seed)

    # for builders and tools that read shapes without stepping
    @property
    def n_lanes(self) -> int:
        return self.observations[0].n_lanes


__all__ = ["NetworkEnv", "TrafficLight", "make_network_env", "PROGRAMS", "SimulationError", "Box", "use_traci"]
