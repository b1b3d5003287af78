"""Any controller x K scenario seeds -> tidy rows (one dict per episode), summaries and a table.

A row is {"controller", "seed", every metric of the env's info["episode"] (DESIGN.md,
Definitions), and "green_share": the share of decision steps that ended on each green phase, in
program order}, so rows from baselines and from learned policies compare column by column.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Iterable

from . import policy  # noqa: F401  (registers the checkpoint:PATH controller)
from .baselines import Controller, make_controller
from .config import Config

Progress = Callable[[dict, int, int], None]  # (row, episode index from 1, episodes)
# metrics the env reports that are bookkeeping, not a result
NOT_METRICS = ("controller", "seed", "sim_error")


def evaluate(cfg: Config, controller_spec: str | Controller, episodes: int, seed: int,
             progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run `episodes` episodes with scenario seeds seed .. seed+episodes-1 in one env."""
    from .env import make_env  # imports libsumo

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    controller = make_controller(controller_spec, cfg) if isinstance(controller_spec, str) else controller_spec
    rows: list[dict[str, Any]] = []
    env_config = getattr(controller, "env_config", None)  # a trained policy brings how it observes
    if env_config is not None:
        cfg = dataclasses.replace(cfg, env=env_config)
    with make_env(cfg, program=controller.program) as env:
        for k in range(episodes):
            obs, info = env.reset(seed=seed + k)
            controller.reset(env)
            decisions_in = [0] * env.n_actions  # which green each decision step ended on
            while "episode" not in info:
                obs, _, terminated, truncated, info = env.step(controller.act(obs, info))
                decisions_in[int(info["green"])] += 1
                if (terminated or truncated) and "episode" not in info:  # pragma: no cover - env contract
                    raise RuntimeError("episode ended without info['episode']")
            row = {"controller": controller.name, "seed": seed + k,
                   **{key: v for key, v in info["episode"].items() if key != "seed"},
                   "green_share": [n / max(sum(decisions_in), 1) for n in decisions_in]}
            if "sim_error" in info:  # the episode was cut short: keep the row, say why
                row["sim_error"] = info["sim_error"]
            rows.append(row)
            if progress is not None:
                progress(row, k + 1, episodes)
    return rows


def metric_names(rows: Iterable[dict]) -> list[str]:
    """Numeric result columns, in first-seen order."""
    names: list[str] = []
    for row in rows:
        for key, value in row.items():
            if key not in NOT_METRICS and key not in names and isinstance(value, (int, float)) \
                    and not isinstance(value, bool):
                names.append(key)
    return names


def summarize(rows: list[dict]) -> dict[str, tuple[float, float]]:
    """metric -> (mean, sample standard deviation; 0 for a single episode)."""
    out = {}
    for name in metric_names(rows):
        values = [float(r[name]) for r in rows if name in r]
        mean = sum(values) / len(values)
        var = sum((v - mean) ** 2 for v in values) / (len(values) - 1) if len(values) > 1 else 0.0
        out[name] = (mean, math.sqrt(var))
    return out


def format_table(rows_by_controller: dict[str, list[dict]]) -> str:
    """A Markdown table, one metric per line, one 'mean ± std' column per controller."""
    summaries = {name: summarize(rows) for name, rows in rows_by_controller.items()}
    metrics = metric_names(r for rows in rows_by_controller.values() for r in rows)
    header = ["metric", *(f"{name} (n={len(rows)})" for name, rows in rows_by_controller.items())]
    body = [[m, *(_cell(summaries[c].get(m)) for c in rows_by_controller)] for m in metrics]
    if any("green_share" in r for rows in rows_by_controller.values() for r in rows):
        body.append(["green_share (per phase)", *(_shares(rows) for rows in rows_by_controller.values())])
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]

    def fmt(cells: list[str]) -> str:
        return "| " + " | ".join(c.ljust(w) if i == 0 else c.rjust(w)
                                 for i, (c, w) in enumerate(zip(cells, widths))) + " |"
    rule = "|" + "|".join("-" * (w + 1) + (":" if i else "-") for i, w in enumerate(widths)) + "|"
    return "\n".join([fmt(header), rule, *map(fmt, body)])


def _shares(rows: list[dict]) -> str:
    """Mean share of decision steps ending on each green phase, in program order: '41/0/59/0%'."""
    shares = [r["green_share"] for r in rows if "green_share" in r]
    if not shares:
        return "-"
    return "/".join(f"{100 * sum(col) / len(shares):.0f}" for col in zip(*shares)) + "%"


def _cell(stat: tuple[float, float] | None) -> str:
    if stat is None:
        return "-"
    mean, std = stat
    return f"{mean:.2f} ± {std:.2f}"
