"""Episodes of any controller on given seeds: the one episode loop, the controller-spec registry,
summaries and the comparison table. The library behind `dist-tlc evaluate` and the report; the
in-training evaluator process (`evaluator.py`) runs the same loop with its live network.

A row is {"controller", "seed", every metric of the env's info["episode_metrics"] (docs/design.md,
Definitions), "green_share": the share of decision steps that ended on each green phase, in
program order, and "sim_error": SUMO's message if the episode was cut short, else ""}, so rows
from baselines and from learned policies compare column by column.

Controller specs are strings, so a command line or a config can name any controller:
"fixed-time", "fixed-time:20" (green seconds), "actuated", "network-program", "max-pressure",
"max-pressure:0+2" (only those greens), "random", "random:7" (seed), "checkpoint:PATH" (a
trained policy). A plug-in adds its own with `register_controller(prefix, factory)`.
"""
from __future__ import annotations

import dataclasses
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .baselines import Actuated, Controller, FixedTime, MaxPressure, NetworkProgram, Random
from .config import Config, EnvConfig

Progress = Callable[[dict, int, int], None]  # (row, episode index from 1, episodes)
# columns of a row that are bookkeeping, not a result
NOT_METRICS = ("controller", "seed", "sim_error")


# ------------------------------------------------------------------------------ the episode loop
def run_episodes(env: Any, controller: Controller, seeds: Sequence[int], progress: Progress | None = None,
                 on_step: Callable[[], None] | None = None,
                 watch: Callable[[Any, dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """One episode per seed in `env` (already built for the controller's program), one row each.

    The controller acts for every controlled signal at once (a NetworkEnv; a SignalEnv is run
    through its `network`). `watch(net, info)` sees every decision, after reset and after each
    step, with the step's rewards added to a copy of its info as "reward" (K,) (tools/video.py
    records from it, tools/outputs.py writes the per-decision CSV). A row holds the network-wide metrics, "signals" (one dict per signal:
    queue, green shares, switches) and, for a one-signal network, that signal's "green_share"."""
    net = getattr(env, "network", env)
    rows: list[dict[str, Any]] = []
    for k, seed in enumerate(seeds):
        obs, info = net.reset(seed=seed)
        controller.reset(net)
        if watch is not None:
            watch(net, info)
        while "episode_metrics" not in info:
            obs, rewards, terminated, truncated, info = net.step(controller.act(obs, info))
            if watch is not None:
                watch(net, {**info, "reward": rewards})
            if on_step is not None:  # e.g. the in-training evaluator's heartbeat
                on_step()
            if (terminated or truncated) and "episode_metrics" not in info:  # pragma: no cover - env contract
                raise RuntimeError("episode ended without info['episode']")
        ep = info["episode_metrics"]
        row = {"controller": controller.name, "seed": seed, **{key: v for key, v in ep.items() if key != "seed"}}
        if len(ep["signals"]) == 1:  # the share of decision steps that ended on each green
            row["green_share"] = ep["signals"][0]["green_share"]
        row["sim_error"] = info.get("sim_error", "")  # the episode was cut short: keep the row, say why
        rows.append(row)
        if progress is not None:
            progress(row, k + 1, len(seeds))
    return rows


# the agent's safety limits (PhaseMachine): a baseline runs without them, by its own rules
AGENT_LIMITS = ("max_green", "max_red")


def is_baseline(controller: Controller) -> bool:
    """A controller that is not a learned policy (a trained one brings its own limits, `env_config`)."""
    # a learned policy is a GreedyPolicy of dist_tlc.policy, loaded only once one is made: baselines
    # alone evaluate without importing torch (2 s of a core in every `dist-tlc evaluate`)
    policy = sys.modules.get(f"{__package__}.policy")
    learned = policy is not None and isinstance(controller, policy.GreedyPolicy)
    return getattr(controller, "env_config", None) is None and not learned


def baseline_env(env: EnvConfig) -> EnvConfig:
    """The env a baseline runs in: the config's, without the agent's safety limits (env.max_green,
    env.max_red): fixed-time keeps its cycle and max-pressure its choices, in `dist-tlc evaluate` and in
    the report alike. Clearance (env.all_red) and timing stay: they are the junction's."""
    return dataclasses.replace(env, **{f: 0 for f in AGENT_LIMITS})


def limits_set(env: EnvConfig) -> list[str]:
    """'env.max_red = 60'-style names of the agent's safety limits this env sets (for the one line that
    says a baseline runs without them)."""
    return [f"env.{f} = {getattr(env, f)}" for f in AGENT_LIMITS if getattr(env, f)]


def evaluate(cfg: Config, controller_spec: str | Controller, episodes: int, seed: int,
             progress: Progress | None = None,
             watch: Callable[[Any, dict[str, Any]], None] | None = None,
             sumo_log_dir: Path | None = None, guard_baselines: bool = False,
             tripinfo_dir: Path | None = None, engine: str | None = None) -> list[dict[str, Any]]:
    """Run `episodes` episodes with scenario seeds seed .. seed+episodes-1 in one env (SUMO's
    messages of each, warnings included, in sumo_log_dir/seed<N>.log when given; SUMO's tripinfo of
    each in tripinfo_dir/seed<N>.xml when given). A baseline runs without the agent's safety limits
    (`baseline_env`) unless guard_baselines. engine: env.engine for these episodes, whatever the
    config or a trained policy's own config says ("isolated": the same rows in any process)."""
    from .env import make_network_env  # imports libsumo

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    controller = make_controller(controller_spec, cfg) if isinstance(controller_spec, str) else controller_spec
    env_config = getattr(controller, "env_config", None)  # a trained policy brings how it observes
    if env_config is not None:
        cfg = dataclasses.replace(cfg, env=env_config)
    elif is_baseline(controller) and not guard_baselines:
        cfg = dataclasses.replace(cfg, env=baseline_env(cfg.env))
    if engine is not None:
        cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, engine=engine))
    with make_network_env(cfg, program=controller.program, sumo_log_dir=sumo_log_dir, tripinfo_dir=tripinfo_dir) as env:
        return run_episodes(env, controller, [seed + k for k in range(episodes)], progress, watch=watch)


# ------------------------------------------------------------------------------ controller specs
Factory = Callable[[str, Config], Controller]  # (argument after "prefix:", or "", config) -> controller


@dataclass(frozen=True)
class _Entry:
    factory: Factory
    usage: str  # how the spec is written, for error messages and --help


_REGISTRY: dict[str, _Entry] = {}


def register_controller(prefix: str, factory: Factory, *, usage: str = "", replace: bool = False) -> None:
    """Make `make_controller("prefix" or "prefix:ARG", cfg)` call `factory(ARG, cfg)`.

    Replacing a registered factory needs replace=True, so two plug-ins cannot silently shadow each other."""
    if not prefix or ":" in prefix:
        raise ValueError(f"controller prefix must be non-empty and without ':', got {prefix!r}")
    old = _REGISTRY.get(prefix)
    if old is not None and not replace:
        raise ValueError(f"controller {prefix!r} is already registered (pass replace=True to override)")
    _REGISTRY[prefix] = _Entry(factory, usage or (old.usage if old else prefix))


def registered_controllers() -> list[str]:
    """Spec forms of every registered controller, e.g. 'fixed-time[:GREEN_SECONDS]'."""
    return [_REGISTRY[p].usage for p in sorted(_REGISTRY)]


def make_controller(spec: str, cfg: Config) -> Controller:
    """Build the controller a spec names; unknown specs raise ValueError listing the valid ones."""
    prefix, _, arg = spec.strip().partition(":")
    entry = _REGISTRY.get(prefix)
    if entry is None:
        raise ValueError(f"unknown controller {spec!r}; expected one of {', '.join(registered_controllers())}")
    return entry.factory(arg.strip(), cfg)


def _number(spec: str, arg: str, kind: type) -> Any:
    try:
        return kind(arg)
    except ValueError:
        raise ValueError(f"controller {spec!r}: {arg!r} is not a{'n integer' if kind is int else ' number'}") from None


def _no_arg(name: str, make: Callable[[], Controller]) -> Factory:
    def factory(arg: str, cfg: Config) -> Controller:
        if arg:
            raise ValueError(f"controller {name!r} takes no argument, got {name}:{arg}")
        return make()
    return factory


def _max_pressure(arg: str, cfg: Config) -> Controller:
    if not arg:
        return MaxPressure()
    return MaxPressure(tuple(_number("max-pressure:" + arg, g, int) for g in arg.split("+")))


register_controller("fixed-time", lambda arg, cfg: FixedTime(_number("fixed-time:" + arg, arg, float) if arg else 30.0),
                    usage="fixed-time[:GREEN_SECONDS]")
register_controller("actuated", _no_arg("actuated", Actuated))
register_controller("network-program", _no_arg("network-program", NetworkProgram))
register_controller("max-pressure", _max_pressure, usage="max-pressure[:G+G+...]")
register_controller("random", lambda arg, cfg: Random(_number("random:" + arg, arg, int) if arg else cfg.train.seed),
                    usage="random[:SEED]")
def _checkpoint(arg: str, cfg: Config) -> Controller:
    from .policy import CheckpointController  # torch: imported when a learned policy is asked for
    return CheckpointController(arg, cfg)


register_controller("checkpoint", _checkpoint, usage="checkpoint:PATH")  # PATH: a .pt file or a run directory


# ------------------------------------------------------------------------------ summaries and tables
def metric_names(rows: Iterable[dict]) -> list[str]:
    """Numeric result columns, in first-seen order."""
    names: list[str] = []
    for row in rows:
        for key, value in row.items():
            if key not in NOT_METRICS and key not in names and isinstance(value, (int, float)) \
                    and not isinstance(value, bool):
                names.append(key)
    return names


def file_safe(name: str) -> str:
    """A controller's name as part of a file name: letters, digits and "-_." kept, anything else
    "_" ("fixed-time:30" -> "fixed-time_30", "a3c-camera@7681" -> "a3c-camera_7681")."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in name)


def cut_short(rows: Iterable[dict]) -> list[dict]:
    """Episodes a SUMO error ended early: not results, whatever their numbers say."""
    return [r for r in rows if r.get("sim_error")]


def completed(rows: Iterable[dict]) -> list[dict]:
    return [r for r in rows if not r.get("sim_error")]


def summarize(rows: list[dict]) -> dict[str, tuple[float, float]]:
    """metric -> (mean, sample standard deviation; 0 for a single episode), over the episodes that
    ran to their end (an episode cut short by a SUMO error is left out)."""
    out = {}
    rows = completed(rows)
    for name in metric_names(rows):
        values = [float(r[name]) for r in rows if name in r]
        mean = sum(values) / len(values)
        var = sum((v - mean) ** 2 for v in values) / (len(values) - 1) if len(values) > 1 else 0.0
        out[name] = (mean, math.sqrt(var))
    return out


def format_table(rows_by_controller: dict[str, list[dict]]) -> str:
    """A Markdown table, one metric per line, one 'mean ± std' column per controller. Episodes cut
    short by a SUMO error are not in it: a line under the table names each one and its error."""
    summaries = {name: summarize(rows) for name, rows in rows_by_controller.items()}
    metrics = metric_names(r for rows in rows_by_controller.values() for r in completed(rows))
    header = ["metric (mean ± std over episodes)", *(f"{name} (n={len(completed(rows))}" + (f", {len(cut_short(rows))} cut short)"
                                                                  if cut_short(rows) else ")")
                          for name, rows in rows_by_controller.items())]
    body = [[m, *(_cell(summaries[c].get(m)) for c in rows_by_controller)] for m in metrics]
    if any("green_share" in r for rows in rows_by_controller.values() for r in rows):
        body.append(["green_share (per phase)", *(_shares(completed(rows)) for rows in rows_by_controller.values())])
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]

    def fmt(cells: list[str]) -> str:
        return "| " + " | ".join(c.ljust(w) if i == 0 else c.rjust(w)
                                 for i, (c, w) in enumerate(zip(cells, widths))) + " |"
    rule = "|" + "|".join("-" * (w + 1) + (":" if i else "-") for i, w in enumerate(widths)) + "|"
    notes = [f"- not in the table: {name} seed {r['seed']}, cut short by a SUMO error after {r.get('decisions', '?')} "
             f"decisions: {r['sim_error']}" for name, rows in rows_by_controller.items() for r in cut_short(rows)]
    return "\n".join([fmt(header), rule, *map(fmt, body), *([""] + notes if notes else [])])


def natural_key(name: str) -> list:
    """Sort key that puts '2' before '10' (and 'J2' before 'J10'): digit runs compare as numbers."""
    return [(0, int(part), "") if part.isdigit() else (1, 0, part) for part in re.split(r"(\d+)", name) if part]


# HCM signalised-intersection level of service by control delay per vehicle (s): A up to 10, ... F over 80
LOS_THRESHOLDS = ((10.0, "A"), (20.0, "B"), (35.0, "C"), (55.0, "D"), (80.0, "E"))


def level_of_service(delay_s: float) -> str:
    """HCM's letter for a delay per vehicle: A <= 10 s, B <= 20, C <= 35, D <= 55, E <= 80, F above."""
    return next((letter for limit, letter in LOS_THRESHOLDS if delay_s <= limit), "F")


def signal_means(rows: list[dict], key: str = "mean_queue") -> dict[str, float]:
    """tls id -> the mean over episodes of one per-signal metric (completed episodes only; episodes
    from before the metric existed are left out)."""
    by: dict[str, list[float]] = {}
    for r in completed(rows):
        for s in r.get("signals", []):
            if key in s:
                by.setdefault(s["tls_id"], []).append(float(s[key]))
    return {tls: sum(v) / len(v) for tls, v in sorted(by.items(), key=lambda kv: natural_key(kv[0]))}


# the per-signal figures, one column each (signal_rows, the CSV of evaluate --csv and the report)
SIGNAL_COLUMNS = ("controller", "signal", "episodes", "mean_queue", "delay_per_vehicle", "los", "vehicles",
                  "switches", "forced_switches", "mean_reward", "green_share")


def signal_rows(rows_by_controller: dict[str, list[dict]]) -> list[dict[str, Any]]:
    """One dict per (controller, signal): the mean over its completed episodes of each per-signal
    metric, its level of service (from delay_per_vehicle) and its green shares ('41/59%'); signals in
    natural order ('2' before '10')."""
    out = []
    for name, rows in rows_by_controller.items():
        per: dict[str, list[dict]] = {}
        for r in completed(rows):
            for s in r.get("signals", []):
                per.setdefault(s["tls_id"], []).append(s)
        for tls in sorted(per, key=natural_key):
            eps = per[tls]

            def mean(key: str) -> float | str:
                values = [float(e[key]) for e in eps if key in e]
                return sum(values) / len(values) if values else ""
            delay = mean("delay_per_vehicle")
            out.append({"controller": name, "signal": tls, "episodes": len(eps), "mean_queue": mean("mean_queue"),
                        "delay_per_vehicle": delay, "los": level_of_service(delay) if delay != "" else "",
                        "vehicles": mean("vehicles"), "switches": mean("switches"),
                        "forced_switches": mean("forced_switches"), "mean_reward": mean("mean_reward"),
                        "green_share": _shares([{"green_share": e["green_share"]} for e in eps if "green_share" in e])})
    return out


def format_signal_table(rows_by_controller: dict[str, list[dict]]) -> str:
    """Per controlled signal, one column per controller: mean queue on its incoming lanes, delay per
    vehicle and level of service (A-F), and its green shares ('' when the rows hold one signal: the
    main table says it all). Signals in natural order."""
    table = signal_rows(rows_by_controller)
    ids = sorted({r["signal"] for r in table}, key=natural_key)
    if len(ids) < 2:
        return ""
    cell = {(r["controller"], r["signal"]): r for r in table}

    def text(r: dict | None) -> str:
        if r is None:
            return "-"
        delay = f", {r['delay_per_vehicle']:.1f} s {r['los']}" if r["delay_per_vehicle"] != "" else ""
        return f"{r['mean_queue']:.2f}{delay} ({r['green_share']})"
    header = ["signal", *(f"{name}: queue, delay/veh LOS (green shares)" for name in rows_by_controller)]
    body = [[tls, *(text(cell.get((n, tls))) for n in rows_by_controller)] for tls in ids]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(len(header))]
    fmt = lambda cells: "| " + " | ".join(c.ljust(w) if i == 0 else c.rjust(w)  # noqa: E731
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
