"""`dist-tlc compare` (commands/compare.py): per-episode comparison of controllers from `dist-tlc
evaluate --json` rows, the tail and not the mean; and the gridlock signs the report counts too.

For each controller (`episode_tail`): median and worst of a metric over its episodes, on how many
seeds it did worse than the reference controller on the same seed, and how many episodes ended
with more than one vehicle SUMO could not insert (`vehicles_pending`) or a teleport
(`gridlock_signs`), and of those how many had a collision teleport of SUMO's car-following model as
their only sign (`collision_only`: no blocked vehicle, at most one pending: not a jam). A mean with
a large std can hide one gridlocked episode among many good ones; this shows it.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterable


def finite_number(value: Any) -> float | None:
    """A row's value as a finite float, or None (missing, empty, not a number, NaN or infinite)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def episode_tail(rows: list[dict], against: str, metric: str = "mean_waiting_time") -> list[dict]:
    """Per controller of `rows` (one per episode, with "controller" and "seed"): episodes, median and
    worst of `metric`, on how many shared seeds it did worse than `against`, and its episodes with
    gridlock signs. The tail a mean with a large std hides."""
    import statistics
    by: dict[str, dict[str, dict]] = {}
    for r in rows:  # episodes are matched by seed (an agent's may be "epoch:seed")
        by.setdefault(r["controller"], {})[str(r["seed"])] = r
    if against not in by:
        raise ValueError(f"--against {against!r}: no rows for it; controllers are {', '.join(by)}")
    ref = by[against]
    out = []
    for name, eps in by.items():
        values = [float(r[metric]) for r in eps.values()]
        shared = [s for s in eps if s in ref]
        out.append({"controller": name, "episodes": len(values), "median": statistics.median(values),
                    "worst": max(values), "worse_than_ref": sum(float(eps[s][metric]) > float(ref[s][metric])
                                                                 for s in shared),
                    "shared_seeds": len(shared), "gridlock_signs": len(gridlock_signs(eps.values())),
                    "collision_only": len(collision_only(eps.values()))})
    return out


def collision_only(rows: Iterable[dict]) -> list[dict]:
    """Of the episodes with gridlock signs, those whose only sign is a collision teleport: at most
    one vehicle pending and every teleport the rear vehicle of a collision of SUMO's car-following
    model, none a vehicle blocked for time_to_teleport s. Rows without the split (before session
    6) are never counted here."""
    out = []
    for r in gridlock_signs(rows):
        teleports, blocked, collisions = (finite_number(r.get(k)) for k in ("teleports", "teleports_blocked", "collisions"))
        if blocked is None or collisions is None:
            continue
        if (finite_number(r.get("vehicles_pending")) or 0) <= 1 and blocked == 0 and collisions >= (teleports or 0):
            out.append(r)
    return out


def gridlock_signs(rows: Iterable[dict]) -> list[dict]:
    """Episodes that ended with more than one vehicle SUMO could not insert (its lane full back to
    its start) or with a teleport: no waiting-time mean shows these for what they are."""
    return [r for r in rows
            if (finite_number(r.get("vehicles_pending")) or 0) > 1 or (finite_number(r.get("teleports")) or 0) > 0]


ROWS = "the rows `dist-tlc evaluate --json FILE` writes: a list of dicts, one per episode, with controller, seed " \
       "and the metrics"


def read_rows(path: Path, metric: str) -> list[dict]:
    """The episode rows of `path`; a file of another kind (a report's baselines.json, a config) is one
    ValueError saying what was expected."""
    data = json.loads(path.read_text())
    if isinstance(data, dict) and isinstance(data.get("entries"), dict):
        raise ValueError(f"this is a report's baseline cache (baselines.json: rows grouped by run and controller), "
                         f"not a list of rows; compare reads {ROWS}")
    if not isinstance(data, list) or not data or not all(
            isinstance(r, dict) and "controller" in r and "seed" in r for r in data):
        got = f"a list of {len(data)}" if isinstance(data, list) else f"a JSON {type(data).__name__}"
        raise ValueError(f"expected {ROWS}; got {got}{' without controller and seed in every item' if data else ''}")
    missing = [r for r in data if metric not in r]
    if missing:
        have = sorted(k for k, v in data[0].items() if isinstance(v, (int, float)) and not isinstance(v, bool))
        raise ValueError(f"--metric {metric}: {len(missing)} of {len(data)} rows have no such column; numeric "
                         f"columns: {', '.join(have)}")
    return data


def tail_table_md(table: list[dict], against: str, metric: str) -> str:
    """episode_tail's rows as the markdown table `dist-tlc compare` prints."""
    lines = [f"| controller | episodes | median {metric} | worst | seeds worse than {against} | "
             "episodes with >1 pending or a teleport | of them, a collision the only sign |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for t in table:
        lines.append(f"| {t['controller']} | {t['episodes']} | {t['median']:.2f} | {t['worst']:.1f} | "
                     f"{t['worse_than_ref']}/{t['shared_seeds']} | {t['gridlock_signs']} | {t['collision_only']} |")
    return "\n".join(lines)
