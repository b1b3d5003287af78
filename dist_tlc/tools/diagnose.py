"""Where a network's delay is, and what a controller does about it: one episode per controller,
read the way a traffic engineer would look at it (issue 23's diagnosis; docs/results_cities.md).

    python launch/diagnose.py --config configs/fkk_in_baselines.toml --controller max-pressure,actuated --seed 1000000

For each controller, one episode of the scenario, and from it:
- per signal: mean queue on its approaches, mean waiting (s) of the vehicles on them, greens
  never shown or shown under 2% of decisions, switches and forced switches;
- vehicles that could not enter (`vehicles_pending`), by entry road: the most waiting at once,
  at the end, and the first controlled signal on their way (none: the spill-back sits where no
  agent's reward or camera can see it);
- blocked teleports by lane (SUMO's log: vehicles stuck `time_to_teleport` s);
- per signal, what its camera sees: the share of each approach's length within the field of view
  (`env.fov_m`), and how far upstream the previous signal is.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

_TELEPORT = re.compile(r"Teleporting vehicle '([^']+)'; waited too long \((\w+)\), lane='([^']+)'")


def camera_coverage(env: Any) -> list[dict[str, Any]]:
    """Per signal: its approaches' lengths, the share of them a camera of +-fov_m around the junction
    sees, and the distance upstream to the nearest other controlled signal (None: no signal feeds it)."""
    fov = env.cfg.fov_m
    out_edges = {k: {lane.rsplit("_", 1)[0] for lane in s.outgoing} for k, s in enumerate(env.signals)}
    rows = []
    for k, s in enumerate(env.signals):
        c = np.array(s.center)
        seen, total = 0.0, 0.0
        for lane in s.incoming:
            shape = env._lane_shapes[lane]
            seg = np.diff(shape, axis=0)
            lengths = np.hypot(seg[:, 0], seg[:, 1])
            mids = (shape[1:] + shape[:-1]) / 2
            inside = np.abs(mids - c).max(axis=1) <= fov
            seen += float(lengths[inside].sum())
            total += float(lengths.sum())
        fed_by = [j for j in range(env.n_agents) if j != k
                  and out_edges[j] & {lane.rsplit("_", 1)[0] for lane in s.incoming}]
        upstream = [float(np.hypot(*(np.array(env.signals[j].center) - c))) for j in fed_by]
        rows.append({"tls_id": s.tls_id, "greens": s.n_greens, "approach_lanes": len(s.incoming),
                     "approach_m": round(total / max(len(s.incoming), 1), 1),
                     "camera_sees": round(seen / total, 3) if total else 1.0,
                     "nearest_upstream_signal_m": round(min(upstream), 1) if upstream else None})
    return rows


class _Watch:
    """What one episode shows decision by decision (episodes.run_episodes' watch): the camera
    coverage, vehicles waiting to enter by entry road, each signal's waiting per queued vehicle."""

    def __init__(self) -> None:
        self.coverage: list[dict[str, Any]] = []
        self.pending_max: Counter = Counter()
        self.pending_first: dict[str, int] = {}
        self.end_pending: Counter = Counter()
        self.waiting: dict[int, list[float]] = defaultdict(list)
        self.agents: list[str] = []

    def __call__(self, env: Any, info: dict[str, Any]) -> None:
        if not self.coverage:
            self.coverage, self.agents = camera_coverage(env), list(env.agents)
        if "reward" not in info:  # the reset: nothing has happened yet
            return
        sumo = env._sumo
        by_edge: Counter = Counter()
        for vid in sumo.simulation.getPendingVehicles():
            route = sumo.vehicle.getRoute(vid)
            by_edge[route[0]] += 1
            if route[0] not in self.pending_first:
                self.pending_first[route[0]] = env._first_signal(route)
        for edge, n in by_edge.items():
            self.pending_max[edge] = max(self.pending_max[edge], n)
        if "episode_metrics" in info:
            self.end_pending = by_edge
        queue = info["queue"]
        for k in range(env.n_agents):
            self.waiting[k].append(float(info["delay"][k]) / float(queue[k]) if queue[k] else 0.0)


def one_episode(cfg: Any, controller_spec: str, seed: int, log_dir: Path) -> dict[str, Any]:
    """One episode of a controller, run by `dist-tlc evaluate`'s rules (episodes.evaluate), and
    what the watch saw of it."""
    from ..episodes import evaluate

    watch = _Watch()
    metrics = evaluate(cfg, controller_spec, 1, seed, watch=watch, sumo_log_dir=log_dir)[0]
    teleports: Counter = Counter()
    for path in log_dir.glob(f"seed{seed}.log"):
        for m in _TELEPORT.finditer(path.read_text(errors="replace")):
            if m.group(2) in ("jam", "yield", "wrongLane"):
                teleports[m.group(3)] += 1
    per_signal = []
    for k, s in enumerate(metrics["signals"]):
        shares = s["green_share"]
        per_signal.append({"tls_id": s["tls_id"], "mean_queue": round(s["mean_queue"], 2),
                        "mean_wait_of_queued_s": round(float(np.mean(watch.waiting[k])), 1),
                        "greens_unused": [g for g, x in enumerate(shares) if x < 0.02],
                        "green_share": [round(x, 2) for x in shares], "switches": s["switches"],
                        "forced_switches": s["forced_switches"], **watch.coverage[k]})
    first = watch.pending_first
    pending = [{"entry_edge": e, "most_at_once": n, "at_end": watch.end_pending.get(e, 0),
                "first_signal": watch.agents[first[e]] if first.get(e, -1) >= 0 else None}
               for e, n in watch.pending_max.most_common()]
    keep = ("mean_delay", "mean_waiting_time", "mean_queue", "vehicles_finished", "vehicles_pending",
            "pending_delay_s", "teleports_blocked", "collisions", "switches", "forced_switches")
    return {"controller": controller_spec, "seed": seed, **{k: metrics[k] for k in keep},
            "signals": per_signal, "pending_by_entry": pending,
            "blocked_teleports_by_lane": dict(teleports.most_common())}


def format_report(rep: dict[str, Any]) -> str:
    lines = [f"## {rep['controller']}, seed {rep['seed']}",
             f"network delay {rep['mean_delay']:.2f} s/trip, waiting {rep['mean_waiting_time']:.2f} s/veh, "
             f"{rep['vehicles_finished']} finished, {rep['vehicles_pending']} never entered "
             f"({rep['pending_delay_s']:.0f} s of delay), {rep['teleports_blocked']} blocked teleports, "
             f"{rep['switches']} switches ({rep['forced_switches']} forced)", "",
             "| signal | greens | queue | wait of queued (s) | unused greens | green shares | switches (forced) | "
             "approach (m) | camera sees | upstream signal (m) |",
             "|---|---:|---:|---:|---|---|---:|---:|---:|---:|"]
    for s in rep["signals"]:
        lines.append(f"| {s['tls_id'][:28]} | {s['greens']} | {s['mean_queue']:.2f} | {s['mean_wait_of_queued_s']:.1f} | "
                     f"{','.join(map(str, s['greens_unused'])) or '-'} | {'/'.join(f'{100 * x:.0f}' for x in s['green_share'])} | "
                     f"{s['switches']} ({s['forced_switches']}) | {s['approach_m']:.0f} | {100 * s['camera_sees']:.0f}% | "
                     f"{s['nearest_upstream_signal_m'] if s['nearest_upstream_signal_m'] is not None else '-'} |")
    if rep["pending_by_entry"]:
        lines += ["", "| entry road (vehicles that could not enter) | most at once | at the end | first signal on the way |",
                  "|---|---:|---:|---|"]
        for p in rep["pending_by_entry"][:10]:
            lines.append(f"| {p['entry_edge']} | {p['most_at_once']} | {p['at_end']} | {p['first_signal'] or 'none'} |")
    if rep["blocked_teleports_by_lane"]:
        lines += ["", "blocked teleports by lane: " + ", ".join(f"{lane} {n}" for lane, n in
                                                          list(rep["blocked_teleports_by_lane"].items())[:10])]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from ..config import ConfigError, load_config, parse_overrides
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", required=True)
    p.add_argument("--controller", default="network-program,actuated,max-pressure")
    p.add_argument("--seed", type=int, default=1_000_000)
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--json", help="write the reports (a list, one per controller) here")
    a = p.parse_args(argv)
    try:
        cfg = load_config(a.config, parse_overrides(a.set) if a.set else None)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    reports = []
    with tempfile.TemporaryDirectory(prefix="dist_tlc_diagnose_") as tmp:
        for i, spec in enumerate(s.strip() for s in a.controller.split(",") if s.strip()):
            print(f"{spec}: one episode of seed {a.seed} ...", file=sys.stderr, flush=True)
            rep = one_episode(cfg, spec, a.seed, Path(tmp) / str(i))
            reports.append(rep)
            print(format_report(rep) + "\n", flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(reports, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
