"""The files `dist-tlc evaluate` writes beside its tables: per-signal figures and per-decision rows.

    dist-tlc evaluate --config grid4x4_baselines --controller actuated,max-pressure --episodes 3 \
        --csv signals.csv --decisions-csv decisions.csv --tripinfo tripinfo/

- `write_signal_csv`: one row per controller and signal, the mean over its episodes of each
  per-signal figure (episodes.SIGNAL_COLUMNS: queue, delay per vehicle and its level of service,
  vehicles, switches, reward, green shares). The report writes the same file (signals.csv).
- `DecisionLog`: one row per decision per signal, like sumo-rl's `out_csv_name` (which writes one per
  step with the system's and each agent's waiting time): the simulated time, the green the signal
  shows, whether it switched (or was forced to), its queue, the waiting seconds the step added on
  its incoming lanes, their accumulated waiting time D_t, its reward, and the network's totals.
  Written from the episode loop's watch hook (episodes.run_episodes), so the env is not touched.
"""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Callable

from ..episodes import SIGNAL_COLUMNS, signal_rows

DECISION_COLUMNS = ("controller", "seed", "decision", "sim_time", "signal", "green", "switched", "forced", "queue",
                    "wait_added", "delay", "reward", "network_queue", "network_wait_added", "network_delay")


def write_signal_csv(path: str | Path, rows_by_controller: dict[str, list[dict]]) -> list[dict[str, Any]]:
    """The per-signal figures of evaluation rows ({controller: rows}) as a CSV; returns its rows."""
    table = signal_rows(rows_by_controller)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SIGNAL_COLUMNS)
        w.writeheader()
        for row in table:
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in row.items()})
    return table


class DecisionLog:
    """A CSV of every decision of every signal. `log.watch(controller_name)` is a run_episodes watch
    for one controller's episodes (several controllers share the file, a column tells them apart);
    close() finishes the file. Each episode's rows are flushed when it ends."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(DECISION_COLUMNS)
        self.rows = 0

    def watch(self, controller: str) -> Callable[[Any, dict[str, Any]], None]:
        decision = 0

        def see(net: Any, info: dict[str, Any]) -> None:
            nonlocal decision
            if "reward" not in info:  # after reset: the episode starts, no decision yet
                decision = 0
                return
            decision += 1
            queue, wait, delay = info["queue"], info["wait_added"], info["delay"]
            totals = (int(sum(queue)), f"{float(sum(wait)):g}", f"{float(sum(delay)):g}")
            for k, tls in enumerate(net.agents):
                self._csv.writerow((controller, info.get("seed", ""), decision, f"{float(info['sim_time']):g}", tls,
                                    int(info["green"][k]), int(bool(info["switched"][k])),
                                    int(bool(info["forced"][k])), int(queue[k]), f"{float(wait[k]):g}",
                                    f"{float(delay[k]):g}", f"{float(info['reward'][k]) + 0.0:.6g}", *totals))
                self.rows += 1
            if "episode_metrics" in info:
                self._file.flush()
        return see

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def watchers(*fns: Callable[[Any, dict[str, Any]], None] | None) -> Callable[[Any, dict[str, Any]], None] | None:
    """One run_episodes watch that calls each given one in turn (None when none is given)."""
    given = [f for f in fns if f is not None]
    if not given:
        return None
    if len(given) == 1:
        return given[0]

    def both(net: Any, info: dict[str, Any]) -> None:
        for f in given:
            f(net, info)
    return both
