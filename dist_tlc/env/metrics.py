"""An episode's metrics (docs/design.md, Definitions): what the env tallies decision by decision, what
SUMO says at the episode's end, and the one pure function that makes the metrics of both.

`EpisodeTally` is filled by the step loop; `read_end` is the only part that talks to SUMO; and
`episode_metrics(tally, end, ...)` is arithmetic alone, so it can be checked on made-up reads.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from libsumo import constants as tc

from .session import TRACI_ERRORS

# SUMO's per-trip statistics of the vehicles that finished (device.tripinfo.vehicleTripStatistics.*)
TRIP_STATS = ("count", "waitingTime", "timeLoss", "departDelay", "duration")
BLOCKED = ("jam", "yield", "wrongLane")  # the teleport kinds that are signs of gridlock (not collisions)


class EpisodeTally:
    """Per agent, what the episode's decisions add up: the queue summed over its simulated seconds
    (its halted vehicle-seconds), rewards, switches (forced ones too), the greens shown, and which
    vehicles a decision's read saw on each agent's incoming lanes."""

    def __init__(self, n_agents: int, n_actions: int):
        K = n_agents
        self.queue_sum = np.zeros(K)
        self.seconds = 0
        self.reward_sum = np.zeros(K)
        self.decisions = 0
        self.switches = np.zeros(K, np.int64)
        self.forced = np.zeros(K, np.int64)
        self.green_steps = np.zeros((K, n_actions), np.int64)
        self.seen: set[tuple[int, str]] = set()  # (agent, vehicle) seen on its incoming lanes this episode

    def add_seconds(self, wait_added: np.ndarray, seconds: int) -> None:
        """A decision's simulated seconds and, per agent, the halted vehicle-seconds they added."""
        self.queue_sum += wait_added
        self.seconds += seconds

    def add_decision(self, reward: np.ndarray, switched: np.ndarray, forced: np.ndarray, greens: np.ndarray) -> None:
        self.reward_sum += reward
        self.decisions += 1
        self.switches += switched
        self.forced += forced
        self.green_steps[np.arange(len(greens)), greens] += 1


@dataclass
class EndReads:
    """What SUMO says at an episode's end. The vehicles still running are those of the last
    decision's read (an episode cut short by a SUMO error has no final read: its rows are left out
    of every table)."""

    trip: dict[str, float]  # TRIP_STATS of the finished vehicles (means, "count" their number); 0 where SUMO has none
    teleports: int = 0
    blocked: int = 0  # teleports of the BLOCKED kinds
    collisions: int = 0
    now: float = 0.0  # the simulation time
    running_waiting: list[float] = field(default_factory=list)  # per running vehicle: accumulated waiting s
    running_time_loss: list[float] = field(default_factory=list)
    running_depart_delay: list[float] = field(default_factory=list)
    pending_depart_delay: list[float] = field(default_factory=list)  # per vehicle SUMO could not insert yet


def read_end(sumo: Any, running: Sequence[dict]) -> EndReads:
    """SUMO's end-of-episode statistics, and the running vehicles of the last context read."""
    def param(key: str) -> float:  # one of SUMO's simulation statistics, 0 where it has none
        try:
            return float(sumo.simulation.getParameter("", key))
        except (*TRACI_ERRORS, ValueError):
            return 0.0
    trip = {name: param(f"device.tripinfo.vehicleTripStatistics.{name}") for name in TRIP_STATS}
    # A teleport is a vehicle SUMO moved on after it was blocked time_to_teleport s (a jam, a
    # blocked turn it had to yield for, or a lane it could not change to: the signs of gridlock),
    # or the rear vehicle of a collision of SUMO's car-following model (not a jam at all).
    teleports = int(param("stats.teleports.total"))
    blocked = sum(int(param(f"stats.teleports.{why}")) for why in BLOCKED)
    collisions = int(param("stats.safety.collisions"))
    # Vehicles due to depart that SUMO could not insert because their lane is full back to its
    # start: a spill-back the waiting time cannot see (they are not in the network yet).
    pending = list(sumo.simulation.getPendingVehicles())
    now = sumo.simulation.getTime()
    return EndReads(trip, teleports, blocked, collisions, now,
                    [v[tc.VAR_ACCUMULATED_WAITING_TIME] for v in running],
                    [v.get(tc.VAR_TIMELOSS, 0.0) for v in running],
                    [v.get(tc.VAR_DEPART_DELAY, 0.0) for v in running],
                    [sumo.vehicle.getDepartDelay(p) for p in pending])


def episode_metrics(tally: EpisodeTally, end: EndReads, tls_ids: Sequence[str], n_greens: Sequence[int],
                    begin: float, seed: int) -> dict[str, Any]:
    """Per-episode metrics, network-wide, plus under "signals" the per-signal figures: one dict per
    signal, in `tls_ids` order (the key every episode row keeps, in evaluate's JSON and the CSVs)."""
    stat = end.trip
    finished = int(stat["count"])
    n_running = len(end.running_waiting)
    wait = stat["waitingTime"] * finished + sum(end.running_waiting)
    loss = stat["timeLoss"] * finished + sum(end.running_time_loss)
    n = max(finished + n_running, 1)
    pending_delay = sum(max(0.0, d) for d in end.pending_depart_delay)
    n_pending = len(end.pending_depart_delay)
    delay = ((stat["timeLoss"] + stat["departDelay"]) * finished
             + sum(tl + max(0.0, dd) for tl, dd in zip(end.running_time_loss, end.running_depart_delay))
             + pending_delay)
    ep = tally
    seconds = max(ep.seconds, 1)
    decisions = max(ep.decisions, 1)
    K = len(tls_ids)
    # per signal: halted seconds on its incoming lanes per vehicle a decision's read saw there
    served = np.bincount(np.array([k for k, _ in ep.seen], np.int64), minlength=K)
    per_signal = [{"tls_id": tls, "mean_queue": float(ep.queue_sum[k] / seconds),
                "delay_per_vehicle": float(ep.queue_sum[k] / served[k]) if served[k] else 0.0,
                "vehicles": int(served[k]),
                "mean_reward": float(ep.reward_sum[k] / decisions), "switches": int(ep.switches[k]),
                "forced_switches": int(ep.forced[k]),
                "green_share": (ep.green_steps[k, : n_greens[k]] / decisions).tolist()}
               for k, tls in enumerate(tls_ids)]
    return {"mean_queue": float(ep.queue_sum.mean() / seconds),
            "mean_waiting_time": wait / n, "mean_time_loss": loss / n,
            "mean_delay": delay / max(finished + n_running + n_pending, 1),
            "mean_trip_duration": stat["duration"],
            "vehicles_finished": finished, "vehicles_unfinished": n_running, "vehicles_pending": n_pending,
            "pending_delay_s": pending_delay,
            "throughput_per_hour": finished * 3600.0 / max(end.now - begin, 1.0),
            "mean_reward": float(ep.reward_sum.mean() / decisions),
            "teleports": end.teleports, "teleports_blocked": end.blocked, "collisions": end.collisions,
            "switches": int(ep.switches.sum()),
            "forced_switches": int(ep.forced.sum()), "decisions": ep.decisions,
            "seed": seed, "signals": per_signal}
