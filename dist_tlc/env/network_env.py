"""NetworkEnv: the controlled signals of one SUMO network as agents of one SUMO simulation.

The first env of a process runs on libsumo (one simulation per process); an env made while it is
open runs its own `sumo` over TraCI, slower, with the same episodes (docs/design.md). All agents
decide together every `delta_t` simulated seconds; each has its own phase machine (yellow on a
switch, min green, optional max green and max red), observation, reward and action mask over a
common padded action count. Signals the scenario does not control keep their own programs.

This module is the step loop and what it reads from SUMO; each of its parts can be read and
tested alone:
- session.py: the SUMO session (which backend, SUMO's arguments, start / load / close);
- topology.py: the signals and the matrices over their lanes, from the network read once;
- reads.py: what a decision's vehicle read counts (per lane, per agent; max_red by lane's progress);
- phases.py: each signal's phase machine, and the actuated program's XML;
- rewards.py: each agent's reward of its measures and the shaping (pending, scale, neighbours);
- metrics.py: the episode's tally and its metrics, from SUMO's end-of-episode statistics.

Reads are batched, so the cost per decision does not grow as Python loops over agents x vehicles:
- per simulated second: one `lane.getAllSubscriptionResults()` for every lane any agent needs
  (halting each second: the waiting seconds added, the episode's mean queue), summed per agent
  with one matrix product;
- per decision: one context subscription of every vehicle in the network (position, heading,
  size, lane, accumulated waiting time, time loss, depart delay), active for the last simulated
  second only, from which every agent's delay and camera frame are computed in numpy;
- the signal states are written only when they change.

`step(actions)` takes an int array (K,) and returns arrays batched over agents: observations
(K, *obs_shape), rewards (K,), one terminated and one truncated flag (episodes end for all
agents together), and an info dict of per-agent arrays (docs/design.md, "Network environment").
"""
from __future__ import annotations

import itertools
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from libsumo import constants as tc

from ..camera import Camera, junction_geometry, vehicle_corners
from ..config import Config, EnvConfig
from ..observations import Observation, SignalView, make_observation, observation_class
from ..scenario import Scenario, load_scenario, network_layout
from . import session
from .errors import SimulationError
from .metrics import EpisodeTally, episode_metrics, read_end
from .phases import PhaseMachine, actuated_program, green_phases
from .reads import count_vehicles, first_signal, progress
from .rewards import agent_rewards, shape
from .session import SUMO_ERRORS as _SUMO_ERRORS, TRACI_ERRORS as _TRACI_ERRORS, Session, sumo_args, use_traci
from .spaces import Box, Discrete
from .topology import Topology, TrafficLight, green_lanes, link_neighbours

# "agent": step(actions) picks the greens; "actuated": SUMO's actuated program over each signal's
# greens (built by _actuated_file); "network": the programs in the network file, as they are. Under
# the last two, step(None) lets SUMO drive every controlled signal.
PROGRAMS = ("agent", "actuated", "network")
# vehicle variables read at each decision: SUMO evaluates and converts each one for every vehicle,
# so only what is needed: lane and waiting time always (delay, counts), the picture's for frames,
# time loss and depart delay at the episode's last decision (its metrics)
_VEH_BASE = [tc.VAR_LANE_ID, tc.VAR_ACCUMULATED_WAITING_TIME, tc.VAR_SPEED]
_VEH_PICTURE = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH]
_VEH_END = [tc.VAR_TIMELOSS, tc.VAR_DEPART_DELAY]
# Two measures of halting, kept apart (issue 26 compares them before any is changed):
# - halting each second (_halting_each_second): SUMO's own count, _HALT, read from the edge and lane
#   subscriptions every simulated second; the waiting seconds added (wait_added, its reward) and the
#   episode's mean queue and delay per vehicle;
# - halting at the decision (_halting_at_decision): the vehicles of the decision's context read whose
#   speed is below reads.HALTING_SPEED, per lane (reads.count_vehicles); info's queue, the queue
#   reward, observations, demand (phase requests, baselines) and max_red by lane.
_HALT = tc.LAST_STEP_VEHICLE_HALTING_NUMBER  # halting each second, per edge where it can be (Topology.units)
_ACTUATED_ID = "dist_tlc_actuated"
_MAX_VEHICLE_M = 30.0  # vehicles whose front is this far outside a frame cannot reach into it
# the session's state, read here by tests and older code: network_env.libsumo is the slot's handle
# (traci after use_traci), _owner the session holding it, _said_traci the one fallback line said
_SESSION_STATE = ("libsumo", "_owner", "_started", "_binary", "_said_traci")


def __getattr__(name: str) -> Any:
    if name in _SESSION_STATE:
        return getattr(session, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _controlled_junctions(sumo: Any, tls: str, link_in: list[str]) -> list[str]:
    """The junctions a signal controls: libsumo lists them; TraCI has no such call, so there they
    are the junctions its controlled lanes lead into (the same set; callers do not rely on order)."""
    if hasattr(sumo.trafficlight, "getControlledJunctions"):
        return list(sumo.trafficlight.getControlledJunctions(tls))
    return sorted({sumo.edge.getToJunction(sumo.lane.getEdgeID(lane)) for lane in link_in if lane})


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
        # teleported, emergency braking); None: warnings off, the log in the workdir
        self.sumo_log_dir = None if sumo_log_dir is None else Path(sumo_log_dir)
        if self.sumo_log_dir is not None:
            self.sumo_log_dir.mkdir(parents=True, exist_ok=True)
        # SUMO's tripinfo of each episode (seed<N>.xml, vehicles still running at the end included);
        # None: none written (a tripinfo device costs about a quarter of a step)
        self.tripinfo_dir = None if tripinfo_dir is None else Path(tripinfo_dir)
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
                         additional=self._actuated_file() if self.program == "actuated" else None)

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
        self._lane_shapes = shapes = {lane: np.array(self._sumo.lane.getShape(lane), np.float64)
                                      for lane in self._sumo.lane.getIDList()}
        # Same seed, same episode. A vehicle draws its randomness (driver imperfection, lane-change
        # and insertion choices) from its lane's generator, lane i using generator i mod --thread-rngs
        # (64 by default). Lanes that share a generator interleave their draws in the order SUMO
        # visits its active lanes, and that order follows where the lanes sit in memory: on a network
        # of more than 64 lanes (internal lanes count) an episode then depends on the process's memory
        # layout (address randomisation, PYTHONHASHSEED, what ran before). One generator per lane
        # makes each lane's stream its own (docs/design.md, "Same seed, same result").
        self._n_rngs = len(shapes)
        self._lane_widths = {lane: self._sumo.lane.getWidth(lane) for lane in shapes}
        self._edge_lanes: dict[str, list[str]] = {}  # normal edges only: internal ones start with ':'
        for lane in shapes:
            if not lane.startswith(":"):
                self._edge_lanes.setdefault(self._sumo.lane.getEdgeID(lane), []).append(lane)
        self.signals: list[TrafficLight] = []
        for tls in self.agents:
            logic = self._sumo.trafficlight.getAllProgramLogics(tls)[0]
            greens = green_phases([p.state for p in logic.phases])
            links = self._sumo.trafficlight.getControlledLinks(tls)
            link_in = [ls[0][0] if ls else "" for ls in links]
            link_out = [ls[0][1] if ls else "" for ls in links]
            # every (incoming, outgoing) lane pair a link index controls: an index can hold several
            # (real networks: lanes that share a signal head), and each lane counts
            moves = [[(a, b) for a, b, *_ in ls if a and b] for ls in links]
            junctions = _controlled_junctions(self._sumo, tls, link_in)
            pos = np.array([self._sumo.junction.getPosition(j) for j in junctions], np.float64)
            sig = TrafficLight(tls, greens, junctions, tuple(pos.mean(axis=0)), link_in, link_out,
                         sorted({a for m in moves for a, _ in m}), sorted({b for m in moves for _, b in m}),
                         PhaseMachine(greens, self.cfg.yellow_time, self.cfg.min_green, self.cfg.max_green,
                                      self.cfg.max_red, self.cfg.all_red, self.cfg.max_red_by, link_in))
            sig.moves = moves
            sig.green_in = green_lanes(greens, sig.incoming, moves)
            if observation_class(self.cfg.observation).uses_camera:  # else built on a first render()
                sig.camera = self._camera(sig)
            self.signals.append(sig)
        self.n_agents = len(self.signals)
        self.n_actions = max(s.n_greens for s in self.signals)
        self.action_mask = np.zeros((self.n_agents, self.n_actions), bool)
        for k, s in enumerate(self.signals):
            self.action_mask[k, : s.n_greens] = True
        link_neighbours(self.signals)
        # one table of every lane an agent reads; per-agent sums are matrix products over it (topology.py)
        topo = self._topology = Topology(self.signals, self._edge_lanes)
        self.lanes, self._lane_index = topo.lanes, topo.index
        self._in_matrix, self._out_matrix = topo.in_matrix, topo.out_matrix
        self._lane_owner = topo.lane_owner  # incoming lane -> its agent (delay is measured there)
        self._in_idx, self._lane_edge = topo.in_idx, topo.lane_edge
        # what is read every second (halting each second), per unit: an incoming edge or lane
        self._edge_owner = topo.edge_owner  # an incoming road's signal
        self._unit_edges, self._unit_lanes, self._unit_matrix = topo.unit_edges, topo.unit_lanes, topo.unit_matrix
        self._halting_each_second = np.zeros((self.cfg.delta_t, topo.unit_matrix.shape[1]))  # a row per second
        # max_red by lane needs, per decision, which incoming lanes a vehicle has left (PhaseMachine)
        self._lane_rule = self.program == "agent" and bool(self.cfg.max_red) and self.cfg.max_red_by == "lane"
        self._on_incoming: dict[str, int] = {}  # vehicle -> the incoming lane it was on at the last read
        self._lane_moved = np.zeros(len(self.lanes), bool)
        # one vehicle context subscription covers the whole network: centred on the junction nearest
        # the middle of the lanes' bounding box, reaching every lane end
        pts = np.concatenate(list(self._lane_shapes.values()))
        mid = (pts.min(axis=0) + pts.max(axis=0)) / 2
        self._ctx_junction = min((j for s in self.signals for j in s.junctions),
                                 key=lambda j: float(np.hypot(*(np.array(self._sumo.junction.getPosition(j)) - mid))))
        c = np.array(self._sumo.junction.getPosition(self._ctx_junction))
        self._radius = float(np.hypot(*(pts - c).T).max() + 10.0)
        self._centers = np.array([s.center for s in self.signals], np.float64)
        # frames need the vehicles' geometry: always for a camera observation, else once render() asked
        self._picture = observation_class(self.cfg.observation).uses_camera
        self._sees_pending = bool(getattr(observation_class(self.cfg.observation), "uses_pending", False))
        n_lanes = max(len(s.incoming) for s in self.signals)
        self.observations: list[Observation] = [make_observation(self.cfg, n_lanes, self.n_actions)
                                                for _ in self.signals]
        self.observation_space = self.observations[0].space()
        self.action_space = Discrete(self.n_actions)

    def _camera(self, sig: TrafficLight) -> Camera:
        """The signal's camera: lanes within its view, the junction polygons, a stop bar per link."""
        polys = [np.array(self._sumo.junction.getShape(j), np.float64).reshape(-1, 2) for j in sig.junctions]
        geometry = junction_geometry(sig.center, sig.incoming, sig.link_in, self._lane_shapes, self._lane_widths,
                                     polys, self.cfg.fov_m)
        return Camera(geometry, self.cfg.fov_m, self.cfg.frame_size)

    def _actuated_file(self) -> Path:
        """SUMO's actuated controller over each controlled signal's own greens (in program order)."""
        path = self.workdir / "actuated.add.xml"
        if not path.exists():  # the greens from the file: SUMO may not run yet
            layout = {tls: greens for tls, (greens, _) in network_layout(self.scenario).items()}
            path.write_text(actuated_program(layout, _ACTUATED_ID, self.cfg.min_green, self.cfg.yellow_time,
                                             self.cfg.all_red))
        return path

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
            if self.program == "actuated":
                for s in self.signals:
                    self._sumo.trafficlight.setProgram(s.tls_id, _ACTUATED_ID)
            self._shown = [""] * K
            if self.program == "agent":
                for k, s in enumerate(self.signals):
                    s.phase.reset(0)
                    self._shown[k] = s.phase.state()
                    self._sumo.trafficlight.setRedYellowGreenState(s.tls_id, self._shown[k])
            self._subscribe_vehicles(final=False)
            for edge in self._unit_edges:
                self._sumo.edge.subscribe(edge, [_HALT])
            for lane in self._unit_lanes:
                self._sumo.lane.subscribe(lane, [_HALT])
            self._sumo.simulationStep()  # the first second: subscriptions now hold values
        except _SUMO_ERRORS as e:
            raise SimulationError(f"SUMO failed at the start of an episode (seed {seed}) of {self._files()}: "
                                  f"{e or type(e).__name__}") from e
        self._green_idx = np.zeros(K, np.int64)
        self._shown_for = np.zeros(K)  # under SUMO's programs: seconds since the green shown last changed
        self._read_shown_states()
        self._halting_at_decision = np.zeros(len(self.lanes))
        self._counts = np.zeros(len(self.lanes))
        self._on_incoming = {}
        self._pending_signal: dict[str, int] = {}  # pending vehicle -> first signal on its route (-1: none)
        self._pending_now = np.zeros(self.n_agents)  # vehicles waiting to enter, by the first signal on their way
        self._tally = EpisodeTally(K, self.n_actions)  # the episode's metrics, decision by decision (metrics.py)
        self._read_lanes()
        self._read_vehicles()
        greens = self._current_greens()
        self._pressures_now = self.action_pressures()  # once a decision: the observations' and info's
        # which greens have a halting vehicle now: what the next step's phase request reads (info shows it)
        self._demand_now = self._demand()
        obs = self._new_batch()
        for k, o in enumerate(self.observations):
            o.reset(self._view(k, greens[k]), out=obs[k])
        return obs, self._info(greens, np.zeros(K, bool), np.zeros(K), np.zeros(K, bool))

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, bool, bool, dict]:
        switched, forced = self._request_greens(actions)
        prev = self._delay
        seconds, sim_error = self._simulate()
        # every halting vehicle waits one more second: the step's queue, second by second, per agent
        wait_added = (self._halting_each_second[:seconds] @ self._unit_matrix.T).sum(axis=0)  # halting each second
        self._tally.add_seconds(wait_added, seconds)
        r = self._rewards(prev, wait_added)
        if self.program != "agent":  # SUMO switched on its own: count changes of the green shown
            before = self._green_idx.copy()
            switched = self._current_greens() != before
            self._shown_for = np.where(switched, 0.0, self._shown_for + self.cfg.delta_t)
        greens = self._current_greens()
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

    def _request_greens(self, actions: Any) -> tuple[np.ndarray, np.ndarray]:
        """Each agent's action asked of its phase machine, with the demand of the last decision (and,
        for max_red by lane, each lane's halting and progress then): which switched, which were forced."""
        K = self.n_agents
        switched = np.zeros(K, bool)
        forced = np.zeros(K, bool)
        if self.program == "agent":
            acts = self._check_actions(actions)
            demand = self._demand_now  # the state at the end of the last step (what its info showed)
            for k, s in enumerate(self.signals):
                if self._lane_rule:  # each lane's halting and progress, read with the vehicles
                    idx = self._in_idx[k]
                    switched[k] = s.phase.request(int(acts[k]), demand[k],
                                                  self._halting_at_decision[idx] > 0,  # halting at the decision
                                                  self._lane_moved[idx])
                else:
                    switched[k] = s.phase.request(int(acts[k]), demand[k])
                forced[k] = s.phase.forced
        elif actions is not None:
            raise ValueError(f"step(actions) under program {self.program!r}: SUMO drives the signals, pass None")
        return switched, forced

    def _simulate(self) -> tuple[int, str]:
        """delta_t simulated seconds: the signal states written when they change, halting each second
        read, and at the end the decision's vehicle read. Returns the seconds simulated and, when
        SUMO failed, its error (the episode ends there; the actor lives on)."""
        last = self.cfg.delta_t - 1
        seconds = 0
        try:
            for second in range(self.cfg.delta_t):
                if second == last:  # the episode ends after this second: its metrics need more
                    self._subscribe_vehicles(final=self._sumo.simulation.getTime() + 1 >= self.end)
                if self.program == "agent":
                    for k, s in enumerate(self.signals):
                        state = s.phase.state()
                        if state != self._shown[k]:
                            self._sumo.trafficlight.setRedYellowGreenState(s.tls_id, state)
                            self._shown[k] = state
                self._sumo.simulationStep()
                if self.program == "agent":
                    for s in self.signals:
                        s.phase.advance(1)
                self._read_lanes(second)
                seconds += 1
            self._read_vehicles()
            self._read_shown_states()
        except _SUMO_ERRORS as e:  # end the episode, keep the actor alive
            return seconds, str(e) or type(e).__name__
        return seconds, ""

    def _rewards(self, prev_delay: np.ndarray, wait_added: np.ndarray) -> np.ndarray:
        """The agents' rewards of the step (rewards.py), with the pending vehicles read when a weight
        or the observation needs them."""
        queue_now = self._in_matrix @ self._halting_at_decision  # halting at the decision (the queue reward)
        pressure = self._in_matrix @ self._counts - self._out_matrix @ self._counts
        r = agent_rewards(self.cfg.reward, self._delay, prev_delay, queue_now, wait_added, pressure)
        # spill-back past the network's edge: vehicles that cannot get in, by the first signal on their way
        self._pending_now = (self._pending_per_agent() if self.cfg.pending_weight or self._sees_pending
                             else np.zeros(self.n_agents))
        return shape(r, self._pending_now, [s.neighbours for s in self.signals], self.cfg.pending_weight,
                     self.cfg.reward_scale, self.cfg.neighbour_reward_weight)

    def _new_batch(self) -> np.ndarray:
        o = self.observations[0]
        return np.empty((self.n_agents, *o.shape), o.dtype)

    def _check_actions(self, actions: Any) -> np.ndarray:
        if actions is None:
            raise ValueError("step(None) is only valid when SUMO drives the signals (program 'actuated' or 'network')")
        acts = np.asarray(actions).reshape(-1)
        if acts.shape != (self.n_agents,):
            raise ValueError(f"step() needs one action per agent ({self.n_agents}), got shape {np.shape(actions)}")
        for k, a in enumerate(acts):
            if not 0 <= int(a) < self.signals[k].n_greens:
                raise ValueError(f"action {int(a)} for signal {self.agents[k]!r}: it has green phases "
                                 f"0..{self.signals[k].n_greens - 1} (info['action_mask'])")
        return acts

    def render(self, agent: int = 0) -> np.ndarray:
        """The camera frame of one agent's junction now."""
        return self._frame(agent)

    # ---------------------------------------------------------------- measurements
    def _subscribe_vehicles(self, final: bool) -> None:
        """Every vehicle in the network, for the coming simulated second only: SUMO evaluates a context
        subscription every step it is active, and we read it once per decision."""
        now = self._sumo.simulation.getTime()
        wanted = _VEH_BASE + (_VEH_PICTURE if self._picture else []) + (_VEH_END if final else [])
        self._sumo.junction.subscribeContext(self._ctx_junction, tc.CMD_GET_VEHICLE_VARIABLE, self._radius,
                                          wanted, now, now + 1)

    def _read_lanes(self, second: int = 0) -> None:
        """Halting each second: SUMO's halting count per unit now, into row `second`, from one read per
        kind of unit."""
        halting = self._halting_each_second[second]
        u = 0
        for names, domain in ((self._unit_edges, self._sumo.edge), (self._unit_lanes, self._sumo.lane)):
            if names:
                res = domain.getAllSubscriptionResults()
                for name in names:
                    v = res.get(name)
                    if v:
                        halting[u] = v[_HALT]
                    u += 1

    def _read_vehicles(self) -> None:
        """The vehicles of the last context subscription as arrays (one pass over SUMO's results),
        and from them each lane's vehicle count and each agent's delay D_t (the accumulated waiting
        seconds of the vehicles on its incoming lanes)."""
        vehicles = self._sumo.junction.getContextSubscriptionResults(self._ctx_junction)
        vs = list(vehicles.values())
        self._veh = vs
        self._veh_ids = list(vehicles)
        self._geometry_read = self._picture
        self._corners: np.ndarray | None = None
        if vs and self._picture:
            pos = np.array([v[tc.VAR_POSITION] for v in vs], np.float64)
            self._veh_x, self._veh_y = pos[:, 0], pos[:, 1]
            self._veh_angle = np.array([v[tc.VAR_ANGLE] for v in vs], np.float64)
            self._veh_len = np.array([v[tc.VAR_LENGTH] for v in vs], np.float64)
            self._veh_wid = np.array([v[tc.VAR_WIDTH] for v in vs], np.float64)
        read = count_vehicles(vs, self._lane_index, self._lane_owner, self.n_agents)  # reads.py
        self._counts, self._delay = read.counts, read.delay
        self._halting_at_decision = read.halting  # halting at the decision
        mine = read.mine
        # which vehicles each agent saw (its metrics' delay per vehicle)
        self._tally.seen.update(zip(read.owner[mine].tolist(), itertools.compress(self._veh_ids, mine)))
        if self._lane_rule:
            self._track_progress(read.lane, mine)
        if not vs or not self._picture:
            z = np.zeros(0, np.float64)
            self._veh_x = self._veh_y = self._veh_angle = self._veh_len = self._veh_wid = z

    def _track_progress(self, lane: np.ndarray, on_incoming: np.ndarray) -> None:
        """Which incoming lanes a vehicle has left across the stop line since the last read (max_red
        by lane; reads.progress)."""
        self._lane_moved, self._on_incoming = progress(self._on_incoming, self._veh_ids, lane, on_incoming,
                                                       self._lane_edge)

    def _read_geometry_now(self) -> None:
        """Positions, headings and sizes of the vehicles of the last read, one call each (render() of
        an env whose observation has no frames; from the next decision on they come with the read)."""
        ids = self._veh_ids
        v = self._sumo.vehicle
        pos = np.array([v.getPosition(i) for i in ids], np.float64).reshape(-1, 2)
        self._veh_x, self._veh_y = pos[:, 0], pos[:, 1]
        self._veh_angle = np.array([v.getAngle(i) for i in ids], np.float64)
        self._veh_len = np.array([v.getLength(i) for i in ids], np.float64)
        self._veh_wid = np.array([v.getWidth(i) for i in ids], np.float64)
        self._geometry_read = self._picture = True
        self._corners = None

    def _pending_per_agent(self) -> np.ndarray:
        """Vehicles due to depart that SUMO could not insert, each charged to the first controlled
        signal on its route: the one whose incoming road it would reach first, however many roads
        (and uncontrolled junctions) lie between its entry and that signal. A vehicle whose route
        meets no controlled signal is charged to none. Routes are read once per vehicle."""
        out = np.zeros(self.n_agents)
        first = self._pending_signal
        for vid in self._sumo.simulation.getPendingVehicles():
            k = first.get(vid)
            if k is None:
                k = first[vid] = self._first_signal(self._sumo.vehicle.getRoute(vid))
            if k >= 0:
                out[k] += 1
        return out

    def _first_signal(self, route: tuple[str, ...]) -> int:
        """The first controlled signal on a route (-1: none; reads.first_signal), SUMO's router asked
        for the way of a vehicle not routed yet."""
        def find_route(start: str, to: str) -> Any:
            try:
                return self._sumo.simulation.findRoute(start, to).edges
            except _TRACI_ERRORS:
                return None
        return first_signal(route, self._edge_owner, find_route)

    def _demand(self) -> np.ndarray:
        """(K, A) bool: which greens of each agent have a halting vehicle on one of their lanes now."""
        return self._topology.demand(self._halting_at_decision, self.n_actions)  # halting at the decision

    def action_pressures(self) -> np.ndarray:
        """(K, A): per agent and green, the movement-based pressure (vehicles in - out); -inf where masked."""
        return self._topology.pressures(self._counts, self.n_actions)

    def _read_shown_states(self) -> None:
        """Under SUMO's own programs, read once per decision which state each signal shows."""
        if self.program != "agent":
            self._shown = [self._sumo.trafficlight.getRedYellowGreenState(s.tls_id) for s in self.signals]

    def _current_greens(self) -> np.ndarray:
        if self.program == "agent":
            return np.array([s.phase.green for s in self.signals], np.int64)
        for k, s in enumerate(self.signals):
            if self._shown[k] in s.greens:
                self._green_idx[k] = s.greens.index(self._shown[k])
        return self._green_idx.copy()

    def _frame(self, k: int) -> np.ndarray:
        sig = self.signals[k]
        if sig.camera is None:
            sig.camera = self._camera(sig)
        if not self._geometry_read:
            self._read_geometry_now()
        if self._corners is None:  # every vehicle's rectangle once per decision, shared by all cameras
            self._corners = vehicle_corners(self._veh_x, self._veh_y, self._veh_angle, self._veh_len, self._veh_wid,
                                            sig.camera.inset_m)
        reach = self.cfg.fov_m + _MAX_VEHICLE_M
        cx, cy = sig.center
        near = (np.abs(self._veh_x - cx) <= reach) & (np.abs(self._veh_y - cy) <= reach)
        return sig.camera.render_corners(self._corners[near], self._shown[k])

    def _view(self, k: int, green: int) -> SignalView:
        """Agent k's measurements at this decision, as observations read them."""
        idx = self._in_idx[k]
        s = self.signals[k]
        agent = self.program == "agent"
        return SignalView(self._halting_at_decision[idx],  # halting at the decision
                          self._counts[idx], int(green), self.n_actions, lambda: self._frame(k),
                          pressures=self._pressures_now[k, : s.n_greens],
                          elapsed=float(s.phase.green_elapsed) if agent else float(self._shown_for[k]),
                          can_switch=bool(s.phase.can_switch()) if agent else self._shown_for[k] >= self.cfg.min_green,
                          pending=float(self._pending_now[k]))

    def _info(self, greens: np.ndarray, switched: np.ndarray, wait_added: np.ndarray,
              forced: np.ndarray) -> dict[str, Any]:
        """The step's info: reads the env's state, writes none of it (the next step must not depend on it)."""
        return {"sim_time": self._sumo.simulation.getTime(),
                "queue": (self._in_matrix @ self._halting_at_decision).astype(np.int64),  # halting at the decision
                "delay": self._delay.copy(), "wait_added": wait_added, "green": greens,
                "switched": switched, "forced": forced, "demand": self._demand_now,
                "action_pressures": self._pressures_now,
                "action_mask": self.action_mask, "seed": self.seed}

    def _episode_metrics(self) -> dict[str, Any]:
        """Per-episode metrics (docs/design.md, Definitions; metrics.py), network-wide, plus one dict per
        signal: the tally of its decisions and SUMO's statistics now, with the last read's vehicles."""
        return episode_metrics(self._tally, read_end(self._sumo, self._veh), self.agents,
                               [s.n_greens for s in self.signals], self.begin, self.seed)

    # for builders and tools that read shapes without stepping
    @property
    def n_lanes(self) -> int:
        return self.observations[0].n_lanes


__all__ = ["NetworkEnv", "TrafficLight", "make_network_env", "PROGRAMS", "SimulationError", "Box", "use_traci"]
