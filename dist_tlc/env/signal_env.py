"""SignalEnv: one signalised junction in libsumo behind the Gymnasium API.

The only module that imports libsumo. Each decision step runs `delta_t` simulated seconds; per
second it sets the signal state (only when it changes) and reads one batched lane subscription
(queues, counts). Per decision it reads one junction context subscription (every nearby
vehicle's position, heading, size, lane and accumulated waiting time) from which the camera
frame, the delay D_t and the reward are computed. No per-vehicle simulator calls.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import libsumo
from libsumo import constants as tc

from ..camera import Camera, RoadGeometry, Snapshot, stop_bars_for_lanes
from ..config import Config, EnvConfig
from ..observations import SignalView, make_observation
from ..scenario import Scenario, load_scenario, signal_layout
from .errors import SimulationError
from .phases import PhaseMachine, green_phases, yellow_between
from .rewards import StepMeasures, reward
from .spaces import Discrete

# "agent": step(action) picks the green; "actuated": SUMO's actuated program over the network's greens
# (built by _actuated_file); "network": the signal program in the network file, as it is (for
# netconvert's default type, a fixed-time plan). Under the last two, step(None) lets SUMO drive.
PROGRAMS = ("agent", "actuated", "network")
_VEH_VARS = [tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_LENGTH, tc.VAR_WIDTH, tc.VAR_LANE_ID,
             tc.VAR_ACCUMULATED_WAITING_TIME, tc.VAR_TIMELOSS]
_LANE_VARS = [tc.LAST_STEP_VEHICLE_HALTING_NUMBER, tc.LAST_STEP_VEHICLE_NUMBER]
_ACTUATED_ID = "dist_tlc_actuated"
_owner: "SignalEnv | None" = None  # libsumo holds one simulation per process
_started = False


def make_env(cfg: Config, program: str = "agent", workdir: Path | None = None) -> "SignalEnv":
    return SignalEnv(load_scenario(cfg.scenario), cfg.env, cfg.scenario.episode_seconds, program, workdir)


class SignalEnv:
    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, scenario: Scenario, env_cfg: EnvConfig, episode_seconds: int,
                 program: str = "agent", workdir: Path | None = None):
        global _owner
        if program not in PROGRAMS:
            raise ValueError(f"program {program!r}; expected one of {PROGRAMS}")
        if _owner is not None:
            raise RuntimeError("libsumo allows one simulation per process: close the other SignalEnv first")
        _owner = self
        self.scenario, self.cfg, self.program = scenario, env_cfg, program
        self.episode_seconds = int(episode_seconds)
        self._own_workdir = workdir is None
        self.workdir = Path(workdir or tempfile.mkdtemp(prefix="dist_tlc_env_"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        self._next_seed = 0
        self._closed = False
        self._start(seed=0)
        self._read_static()
        self.observation = make_observation(env_cfg, len(self.incoming), self.n_actions)
        self.observation_space = self.observation.space()
        self.action_space = Discrete(self.n_actions)

    # ---------------------------------------------------------------- simulator lifecycle
    def _sumo_args(self, seed: int) -> list[str]:
        routes = self.scenario.routes_for_seed(seed, self.workdir)
        args = ["-n", str(self.scenario.net_file), "-r", ",".join(map(str, routes)),
                "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true",
                "--duration-log.disable", "true", "--log", str(self.workdir / "sumo.log"),
                "--time-to-teleport", str(self.cfg.time_to_teleport),
                "--waiting-time-memory", "1000000",  # waiting time accumulates over the whole trip
                "--tripinfo-output", os.devnull,  # enables SUMO's per-trip statistics we read at the end
                "--begin", "0", "--step-length", "1"]
        if self.program == "actuated":
            args += ["--additional-files", str(self._actuated_file())]
        return args + self.scenario.extra_args

    def _start(self, seed: int) -> None:
        global _started
        args = self._sumo_args(seed)
        try:
            if _started:
                libsumo.load(args)
            else:
                libsumo.start(["sumo"] + args)
                _started = True
        except (libsumo.TraCIException, libsumo.FatalTraCIError) as e:
            raise SimulationError(f"SUMO could not load {self._files()}: {e or type(e).__name__}") from e

    def _files(self) -> str:
        """The scenario's files, as an error message names them."""
        sc = self.scenario
        routes = "routes drawn per seed" if sc.generated is not None else ", ".join(map(str, sc.route_files))
        return f"network {sc.net_file} with {routes}"

    def _read_static(self) -> None:
        tls = self.scenario.tls_id
        self.tls_id = tls
        logic = libsumo.trafficlight.getAllProgramLogics(tls)[0]
        self.greens = green_phases([p.state for p in logic.phases])
        self.n_actions = len(self.greens)
        self.phase = PhaseMachine(self.greens, self.cfg.yellow_time, self.cfg.min_green)
        links = libsumo.trafficlight.getControlledLinks(tls)
        self.link_in = [ls[0][0] if ls else "" for ls in links]
        self.link_out = [ls[0][1] if ls else "" for ls in links]
        self.incoming = sorted({l for l in self.link_in if l})
        self.outgoing = sorted({l for l in self.link_out if l})
        self._incoming_set = set(self.incoming)
        self._lane_index = {l: i for i, l in enumerate(self.incoming + self.outgoing)}
        junctions = libsumo.trafficlight.getControlledJunctions(tls)
        self.junction_id = junctions[0]
        pos = np.array([libsumo.junction.getPosition(j) for j in junctions], np.float64)
        self.center = tuple(pos.mean(axis=0))
        # green link mask per action, to compute each phase's pressure with one matrix product
        self._green_mask = np.array([[c in "Gg" for c in g] for g in self.greens], np.float64)
        self._link_in_idx = np.array([self._lane_index.get(l, -1) for l in self.link_in])
        self._link_out_idx = np.array([self._lane_index.get(l, -1) for l in self.link_out])
        reach = max(np.hypot(*(np.array(libsumo.lane.getShape(l)) - self.center).T).max() for l in self.incoming)
        self._radius = float(max(reach, self.cfg.fov_m * 1.5) + 10.0)
        self.camera = Camera(self._geometry(), self.cfg.fov_m, self.cfg.frame_size)

    def _geometry(self) -> RoadGeometry:
        """Lanes within the camera's view, the junction polygon and a stop bar per link."""
        fov = self.cfg.fov_m * 1.5
        lanes = []
        for lane in libsumo.lane.getIDList():
            shape = np.array(libsumo.lane.getShape(lane), np.float64)
            if np.any(np.abs(shape - self.center).max(axis=1) <= fov):
                lanes.append((shape, libsumo.lane.getWidth(lane)))
        ends = {}
        for lane in self.incoming:
            shape = np.array(libsumo.lane.getShape(lane), np.float64)
            d = shape[-1] - shape[-2]
            ends[lane] = (shape[-1], d / (np.linalg.norm(d) or 1.0), libsumo.lane.getWidth(lane))
        junction = np.array(libsumo.junction.getShape(self.junction_id), np.float64).reshape(-1, 2)
        return RoadGeometry(self.center, lanes, junction, stop_bars_for_lanes(ends, self.link_in))

    def _actuated_file(self) -> Path:
        """SUMO's actuated controller over the network's own green phases (built in `program order`)."""
        path = self.workdir / "actuated.add.xml"
        if not path.exists():
            greens = signal_layout(self.scenario)[0]  # from the file: the simulation may not be loaded yet
            min_dur = max(self.cfg.min_green, 5)
            rows = []
            for i, g in enumerate(greens):
                rows.append(f'    <phase duration="{min_dur}" minDur="{min_dur}" maxDur="50" state="{g}"/>')
                y = yellow_between(g, greens[(i + 1) % len(greens)])
                if y != g and self.cfg.yellow_time > 0:
                    rows.append(f'    <phase duration="{self.cfg.yellow_time}" state="{y}"/>')
            path.write_text(
                f'<additional>\n  <tlLogic id="{self.scenario.tls_id}" programID="{_ACTUATED_ID}" type="actuated" offset="0">\n'
                + "\n".join(rows) + "\n  </tlLogic>\n</additional>\n")
        return path

    def close(self) -> None:
        global _owner
        if self._closed:
            return
        self._closed = True
        if _owner is self:
            _owner = None
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> "SignalEnv":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---------------------------------------------------------------- Gymnasium API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if self._closed:
            raise RuntimeError("reset() on a closed SignalEnv")
        seed = self._next_seed if seed is None else int(seed)
        self._next_seed = seed + 1
        self.seed = seed
        self._start(seed)
        try:
            if self.program == "actuated":
                libsumo.trafficlight.setProgram(self.tls_id, _ACTUATED_ID)
            elif self.program == "agent":
                self.phase.reset(0)
                self._shown = self.phase.state()
                libsumo.trafficlight.setRedYellowGreenState(self.tls_id, self._shown)
            self._subscribe_vehicles()
            for lane in self.incoming + self.outgoing:
                libsumo.lane.subscribe(lane, _LANE_VARS)
            libsumo.simulationStep()  # t = 1: subscriptions now hold values
        except (libsumo.TraCIException, libsumo.FatalTraCIError) as e:
            raise SimulationError(f"SUMO failed at the start of an episode (seed {seed}) of {self._files()}: "
                                  f"{e or type(e).__name__}") from e
        self._green_idx = 0
        self._read_shown_state()
        self._halting = np.zeros(len(self._lane_index))
        self._counts = np.zeros(len(self._lane_index))
        self._read_lanes()
        self._vehicles = libsumo.junction.getContextSubscriptionResults(self.junction_id)
        self._delay = self._current_delay()
        self._ep = {"queue_sum": 0.0, "seconds": 0, "reward_sum": 0.0, "decisions": 0, "switches": 0}
        return self.observation.reset(self._view()), self._info(switched=False, wait_added=0.0)

    def step(self, action: int | None) -> tuple[np.ndarray, float, bool, bool, dict]:
        switched = False
        if self.program == "agent":
            if action is None:
                raise ValueError("step(None) is only valid when SUMO drives the signal (program 'actuated' or 'network')")
            switched = self.phase.request(int(action))
        wait_added = 0.0
        sim_error = ""
        try:
            for second in range(self.cfg.delta_t):
                if second == self.cfg.delta_t - 1:
                    self._subscribe_vehicles()
                if self.program == "agent":
                    state = self.phase.state()
                    if state != self._shown:
                        libsumo.trafficlight.setRedYellowGreenState(self.tls_id, state)
                        self._shown = state
                libsumo.simulationStep()
                if self.program == "agent":
                    self.phase.advance(1)
                queue = self._read_lanes(full=second == self.cfg.delta_t - 1)
                wait_added += queue  # every halting vehicle waits one more second
                self._ep["queue_sum"] += queue
                self._ep["seconds"] += 1
            self._vehicles = libsumo.junction.getContextSubscriptionResults(self.junction_id)
            self._read_shown_state()
        except (libsumo.TraCIException, libsumo.FatalTraCIError) as e:  # end the episode, keep the actor alive
            sim_error = str(e) or type(e).__name__
        prev = self._delay
        self._delay = self._current_delay()
        measures = StepMeasures(self._delay, prev, int(self._halting[: len(self.incoming)].sum()),
                                wait_added, self._pressure())
        r = reward(self.cfg.reward, measures) * self.cfg.reward_scale
        self._ep["reward_sum"] += r
        self._ep["decisions"] += 1
        if self.program != "agent":  # SUMO switched on its own: count changes of the green shown
            green_before = self._green_idx
            switched = self._current_green() != green_before
        self._ep["switches"] += int(switched)
        obs = self.observation.step(self._view())
        truncated = bool(sim_error) or libsumo.simulation.getTime() >= self.episode_seconds
        info = self._info(switched, wait_added)
        if sim_error:
            info["sim_error"] = sim_error
        if truncated:
            info["episode"] = self._episode_metrics()
        return obs, float(r), False, truncated, info

    def render(self) -> np.ndarray:
        """The camera frame of the junction now (what a camera observation adds each decision)."""
        return self.camera.render(self._snapshot())

    # ---------------------------------------------------------------- measurements
    def _subscribe_vehicles(self) -> None:
        """Vehicles near the junction, for the coming simulated second only: SUMO evaluates a context
        subscription every step it is active, and we read it once per decision (SUMO's step: -25%)."""
        now = libsumo.simulation.getTime()
        libsumo.junction.subscribeContext(self.junction_id, tc.CMD_GET_VEHICLE_VARIABLE, self._radius,
                                          _VEH_VARS, now, now + 1)

    def _read_lanes(self, full: bool = True) -> float:
        """Halting vehicles on the incoming lanes now; with full, also every lane's halting and counts."""
        res = libsumo.lane.getAllSubscriptionResults()
        if not full:  # the common per-second case: only the queue is needed
            return float(sum(res[lane][tc.LAST_STEP_VEHICLE_HALTING_NUMBER] for lane in self.incoming if lane in res))
        for lane, i in self._lane_index.items():
            v = res.get(lane)
            if v:
                self._halting[i] = v[tc.LAST_STEP_VEHICLE_HALTING_NUMBER]
                self._counts[i] = v[tc.LAST_STEP_VEHICLE_NUMBER]
        return float(self._halting[: len(self.incoming)].sum())

    def _current_delay(self) -> float:
        inc = self._incoming_set
        return float(sum(v[tc.VAR_ACCUMULATED_WAITING_TIME] for v in self._vehicles.values() if v[tc.VAR_LANE_ID] in inc))

    def action_pressures(self) -> np.ndarray:
        """Per green phase: sum over its green links of (vehicles on in-lane - vehicles on out-lane)."""
        cin = np.where(self._link_in_idx >= 0, self._counts[self._link_in_idx], 0.0)
        cout = np.where(self._link_out_idx >= 0, self._counts[self._link_out_idx], 0.0)
        return self._green_mask @ (cin - cout)

    def _pressure(self) -> float:
        n_in = len(self.incoming)
        return float(self._counts[:n_in].sum() - self._counts[n_in:].sum())

    def _read_shown_state(self) -> None:
        """Under SUMO's own program, read once per decision which state the signal shows."""
        if self.program != "agent":
            self._shown = libsumo.trafficlight.getRedYellowGreenState(self.tls_id)

    def _current_green(self) -> int:
        if self.program == "agent":
            return self.phase.green
        if self._shown in self.greens:
            self._green_idx = self.greens.index(self._shown)
        return self._green_idx

    def _snapshot(self) -> Snapshot:
        vs = list(self._vehicles.values())
        if not vs:
            return Snapshot.empty(self._shown)
        pos = np.array([v[tc.VAR_POSITION] for v in vs], np.float64)
        return Snapshot(pos[:, 0], pos[:, 1], np.array([v[tc.VAR_ANGLE] for v in vs], np.float64),
                        np.array([v[tc.VAR_LENGTH] for v in vs], np.float64),
                        np.array([v[tc.VAR_WIDTH] for v in vs], np.float64), self._shown)


    def _view(self) -> SignalView:
        """The signal's measurements at this decision, as observations read them."""
        n_in = len(self.incoming)
        return SignalView(self._halting[:n_in], self._counts[:n_in], self._current_green(), self.n_actions,
                          self.render)

    def _info(self, switched: bool, wait_added: float) -> dict[str, Any]:
        return {"sim_time": libsumo.simulation.getTime(), "queue": int(self._halting[: len(self.incoming)].sum()),
                "delay": self._delay, "wait_added": wait_added, "green": self._current_green(),
                "switched": switched, "action_pressures": self.action_pressures(), "seed": self.seed}

    def _episode_metrics(self) -> dict[str, float]:
        """Per-episode metrics (DESIGN.md). Vehicles still near the junction at the end count with the
        waiting time they have so far, so a policy that starves an approach cannot hide its victims."""
        def stat(name: str) -> float:
            try:
                return float(libsumo.simulation.getParameter("", f"device.tripinfo.vehicleTripStatistics.{name}"))
            except (libsumo.TraCIException, ValueError):
                return 0.0
        finished = int(stat("count"))
        running = list(self._vehicles.values())
        wait = stat("waitingTime") * finished + sum(v[tc.VAR_ACCUMULATED_WAITING_TIME] for v in running)
        loss = stat("timeLoss") * finished + sum(v[tc.VAR_TIMELOSS] for v in running)
        n = max(finished + len(running), 1)
        try:
            teleports = int(libsumo.simulation.getParameter("", "stats.teleports.total"))
        except (libsumo.TraCIException, ValueError):
            teleports = 0
        # Vehicles due to depart that SUMO could not insert because their lane is full back to its
        # start: a spill-back the waiting time above cannot see (they are not in the network yet).
        pending = len(libsumo.simulation.getPendingVehicles())
        ep = self._ep
        return {"mean_queue": ep["queue_sum"] / max(ep["seconds"], 1),
                "mean_waiting_time": wait / n, "mean_time_loss": loss / n,
                "vehicles_finished": finished, "vehicles_unfinished": len(running), "vehicles_pending": pending,
                "mean_reward": ep["reward_sum"] / max(ep["decisions"], 1),
                "teleports": teleports, "switches": ep["switches"], "decisions": ep["decisions"],
                "seed": self.seed}
