"""Who drives a NetworkEnv's signals, and what each shows (`SignalControl`).

Under program "agent" the agents do: each action is checked and asked of its signal's phase machine
(phases.py), and the state a machine shows is written to SUMO when it changes. Under SUMO's own
programs ("actuated": SUMO's actuated controller over each signal's own greens, `actuated_file`;
"network": the programs in the network file) SUMO does: the state each signal shows is read once
per decision, and the green it shows and for how long are counted from it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..config import EnvConfig
from ..scenario import Scenario, network_layout
from .phases import actuated_program
from .topology import TrafficLight

# "agent": step(actions) picks the greens; "actuated": SUMO's actuated program over each signal's
# greens (built by actuated_file); "network": the programs in the network file, as they are. Under
# the last two, step(None) lets SUMO drive every controlled signal.
PROGRAMS = ("agent", "actuated", "network")
ACTUATED_ID = "dist_tlc_actuated"


def actuated_file(workdir: Path, scenario: Scenario, cfg: EnvConfig) -> Path:
    """SUMO's actuated controller over each controlled signal's own greens (in program order)."""
    path = workdir / "actuated.add.xml"
    if not path.exists():  # the greens from the file: SUMO may not run yet
        layout = {tls: greens for tls, (greens, _) in network_layout(scenario, cfg.greens).items()}
        path.write_text(actuated_program(layout, ACTUATED_ID, cfg.min_green, cfg.yellow_time, cfg.all_red))
    return path


class SignalControl:
    """The signals' driver under one program: `shown` (the state each signal shows), and per
    decision the greens shown, how long each has been shown and whether it may switch."""

    def __init__(self, signals: Sequence[TrafficLight], program: str, cfg: EnvConfig,
                 in_idx: Sequence[np.ndarray], lane_rule: bool):
        """in_idx: each signal's incoming lanes as rows of the lane table; lane_rule: max_red by
        lane (a request reads each lane's halting and progress)."""
        self.signals, self.program, self.cfg = signals, program, cfg
        self.agent = program == "agent"
        self.in_idx, self.lane_rule = in_idx, lane_rule

    def start(self, sumo: Any) -> None:
        """An episode loaded: SUMO's actuated program switched on, or each phase machine at its first
        green, shown."""
        if self.program == "actuated":
            for s in self.signals:
                sumo.trafficlight.setProgram(s.tls_id, ACTUATED_ID)
        self.shown = [""] * len(self.signals)
        if self.agent:
            for k, s in enumerate(self.signals):
                s.phase.reset(0)
                self.shown[k] = s.phase.state()
                sumo.trafficlight.setRedYellowGreenState(s.tls_id, self.shown[k])

    def started(self, sumo: Any) -> None:
        """The episode's first second simulated: what SUMO's programs show."""
        K = len(self.signals)
        self.green_idx = np.zeros(K, np.int64)
        self.shown_for = np.zeros(K)  # under SUMO's programs: seconds since the green shown last changed
        self.read_shown(sumo)

    def check(self, actions: Any) -> np.ndarray:
        if actions is None:
            raise ValueError("step(None) is only valid when SUMO drives the signals (program 'actuated' or 'network')")
        acts = np.asarray(actions).reshape(-1)
        if acts.shape != (len(self.signals),):
            raise ValueError(f"step() needs one action per agent ({len(self.signals)}), got shape {np.shape(actions)}")
        for k, a in enumerate(acts):
            if not 0 <= int(a) < self.signals[k].n_greens:
                raise ValueError(f"action {int(a)} for signal {self.signals[k].tls_id!r}: it has green phases "
                                 f"0..{self.signals[k].n_greens - 1} (info['action_mask'])")
        return acts

    def request(self, actions: Any, demand: np.ndarray, halting: np.ndarray,
                moved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each agent's action asked of its phase machine, with the demand of the last decision (and,
        for max_red by lane, each lane's `halting` and progress, `moved`, then): which switched,
        which were forced."""
        K = len(self.signals)
        switched = np.zeros(K, bool)
        forced = np.zeros(K, bool)
        if self.agent:
            acts = self.check(actions)
            for k, s in enumerate(self.signals):
                if self.lane_rule:  # each lane's halting and progress, read with the vehicles
                    idx = self.in_idx[k]
                    switched[k] = s.phase.request(int(acts[k]), demand[k], halting[idx] > 0,  # halting at the decision
                                                  moved[idx])
                else:
                    switched[k] = s.phase.request(int(acts[k]), demand[k])
                forced[k] = s.phase.forced
        elif actions is not None:
            raise ValueError(f"step(actions) under program {self.program!r}: SUMO drives the signals, pass None")
        return switched, forced

    def show(self, sumo: Any) -> None:
        """Before a simulated second: each phase machine's state written where it changed."""
        if self.agent:
            for k, s in enumerate(self.signals):
                state = s.phase.state()
                if state != self.shown[k]:
                    sumo.trafficlight.setRedYellowGreenState(s.tls_id, state)
                    self.shown[k] = state

    def advance(self, sumo: Any) -> None:
        """After a simulated second: the phase machines one second on; with env.clearance_hold, a
        change that has just ended holds red one more second while a vehicle stands inside its
        junction (read only then)."""
        if self.agent:
            for s in self.signals:
                s.phase.advance(1)
                if s.phase.change_ending:
                    s.phase.hold(any(sumo.lane.getLastStepHaltingNumber(lane) for lane in s.inside))

    def read_shown(self, sumo: Any) -> None:
        """Under SUMO's own programs, read once per decision which state each signal shows."""
        if not self.agent:
            self.shown = [sumo.trafficlight.getRedYellowGreenState(s.tls_id) for s in self.signals]

    def greens(self) -> np.ndarray:
        """The green each signal shows (under SUMO's programs: the last green it showed)."""
        if self.agent:
            return np.array([s.phase.green for s in self.signals], np.int64)
        for k, s in enumerate(self.signals):
            if self.shown[k] in s.greens:
                self.green_idx[k] = s.greens.index(self.shown[k])
        return self.green_idx.copy()

    def decided(self, switched: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A decision's switches and the greens now: under SUMO's programs, which signals changed the
        green they show (SUMO switched on its own)."""
        if not self.agent:
            before = self.green_idx.copy()
            switched = self.greens() != before
            self.shown_for = np.where(switched, 0.0, self.shown_for + self.cfg.delta_t)
        return switched, self.greens()

    def elapsed(self, k: int) -> float:
        """Seconds signal k's green has been shown."""
        return float(self.signals[k].phase.green_elapsed) if self.agent else float(self.shown_for[k])

    def can_switch(self, k: int) -> Any:
        """May signal k switch now (under SUMO's programs: has its green been shown min_green)?"""
        return bool(self.signals[k].phase.can_switch()) if self.agent else self.shown_for[k] >= self.cfg.min_green
