"""`dist-tlc evaluate` (dist_tlc/commands/evaluate.py parses its arguments): every controller on the
same K scenario seeds, one comparison table on stdout, progress and notes on stderr, and the rows,
per-signal CSV, decisions, tripinfo, map and videos where asked for.

    rc = run(args, specs)   # args: evaluate's parsed options; specs: the controller specs, split

Exit code: 0; 1 when an episode was cut short by a SUMO error (left out of the table, named under
it); 2 for a bad config, scenario or controller (one line on stderr, `fail`).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..config import ConfigError, load_config, parse_overrides
from ..env import SimulationError
from ..episodes import (cut_short, evaluate, file_safe, format_signal_table, format_table, is_baseline,
                        limits_set, make_controller, signal_means)
from ..scenario import ScenarioError, load_scenario, network_layout
from ..scenario.programs import select_greens


def fail(error: Exception) -> int:
    print(f"error: {error}".replace("\n", " "), file=sys.stderr)
    return 2


def trained_config(specs: list[str]) -> Path | None:
    """The config file of the first checkpoint:RUN_DIR among the specs (its run's config.toml),
    written out for a .pt file; None (the defaults) when no spec is a checkpoint."""
    for spec in specs:
        if not spec.startswith("checkpoint:"):
            continue
        p = Path(spec.split(":", 1)[1])
        run = p if p.is_dir() else p.parent.parent if p.parent.name == "checkpoints" else None
        if run is not None and (run / "config.toml").is_file():
            print(f"evaluating on {run / 'config.toml'} (the config {spec} was trained with; --config to "
                  f"choose another)", file=sys.stderr)
            return run / "config.toml"
        if p.is_file():
            import tempfile
            from ..policy import read_checkpoint, trained_config as saved_config
            state = read_checkpoint(p, spec)
            saved_config(state, p, spec)  # a checkpoint without a readable config fails here, naming it
            out = Path(tempfile.mkdtemp(prefix="dist_tlc_eval_")) / "config.toml"
            out.write_text(state["config"])
            print(f"evaluating on the config {spec} was trained with (--config to choose another)", file=sys.stderr)
            return out
    return None


def warn_if_selected_on(controller, seeds: range) -> None:
    """best.pt was picked by its score on the run's evaluation seeds: scoring it on them again is optimistic."""
    best = getattr(controller, "selected_on", None)
    if best is None:
        return
    overlap = set(seeds) & set(best)
    if overlap:
        print(f"warning: {controller.name} was chosen as the best of its run on seeds {best.start}..{best.stop - 1}; "
              f"{len(overlap)} of these episodes use them, so its score is optimistic (--seed {best.stop} "
              f"or later for seeds it has not seen)", file=sys.stderr)


def note_config_differences(controller, cfg) -> None:
    """A checkpoint evaluated under another config than its run's: say what differs (it observes and
    is guarded as it was trained; the scenario, reward and the rest are the evaluation config's)."""
    trained = getattr(controller, "trained_cfg", None)
    if trained is None:
        return
    from dataclasses import replace
    from ..config import changed_keys
    ours = replace(cfg, env=controller.env_config, train=trained.train, model=trained.model,
                   a3c=trained.a3c, apex=trained.apex, transport=trained.transport)
    changed = [k for k in changed_keys(trained, ours) if k.split(".")[0] in ("scenario", "env")]
    if changed:
        shown = ", ".join(f"{k} = {_value(trained, k)!r} -> {_value(ours, k)!r}" for k in changed[:6])
        more = f" and {len(changed) - 6} more" if len(changed) > 6 else ""
        print(f"note: {controller.name} is evaluated under another config than it was trained with: {shown}{more} "
              f"(its observation and safety limits are its own)", file=sys.stderr)


def _value(cfg, key: str):
    section, name = key.split(".")
    return getattr(getattr(cfg, section), name)


def one_torch_thread() -> None:
    """A checkpoint's forward passes on one torch thread, as the in-training evaluator runs them.
    With torch's default (a thread per core) beside a training run, each forward waits for a
    worker thread the scheduler has put off: on 2 busy cores a grid episode took 320-440 s instead
    of about 30 s (2026-12-16). Same results: the grid A3C checkpoint's episode on seed 1001000
    matched the 2-thread run field for field."""
    import torch
    torch.set_num_threads(1)


def run(args, specs: list[str]) -> int:
    """Evaluate every controller of `specs` as `args` (dist-tlc evaluate's options) asks; the exit code."""
    if args.map:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            return fail(f"--map {args.map} needs matplotlib (pip install matplotlib; a dependency of dist_tlc); "
                        "nothing was evaluated")
    try:
        if args.gui:
            from ..env.network_env import use_traci
            use_traci("sumo-gui")
        cfg = load_config(args.config or trained_config(specs), parse_overrides(args.set), overrides_from="--set")
        scenario = load_scenario(cfg.scenario)  # a user's broken files fail here, before any episode
        if any(spec.startswith("checkpoint:") for spec in specs):
            one_torch_thread()
        controllers = [make_controller(spec, cfg) for spec in specs]
    except (ConfigError, ScenarioError, SimulationError, ValueError, NotImplementedError, FileNotFoundError) as e:
        return fail(e)
    seed = cfg.train.eval_seed if args.seed is None else args.seed
    videos = {}
    if args.video:
        from .video import VideoRecorder, video_paths
        try:
            videos = {c.name: VideoRecorder(path, c.name, args.video_fps)
                      for c, path in zip(controllers, video_paths(args.video, [c.name for c in controllers]))}
        except ValueError as e:
            return fail(e)
    for c in controllers:
        warn_if_selected_on(c, range(seed, seed + args.episodes))
        note_config_differences(c, cfg)
    baselines = [c.name for c in controllers if is_baseline(c)]
    if baselines and limits_set(cfg.env):
        print(f"note: {', '.join(baselines)} run{'s' if len(baselines) == 1 else ''} "
              + (f"under the config's {', '.join(limits_set(cfg.env))} (--guard-baselines)" if args.guard_baselines
                 else f"by {'its' if len(baselines) == 1 else 'their'} own rules, without the agent's safety limits "
                      f"({', '.join(limits_set(cfg.env))}), as in the report; --guard-baselines runs them under it"),
              file=sys.stderr)
    if baselines and cfg.env.greens == "all":
        greens = [g for g, _ in network_layout(scenario).values()]
        n, left_out = sum(map(len, greens)), sum(len(g) - len(select_greens(g, "maximal")) for g in greens)
        if left_out:
            print(f"note: {left_out} of the network's {n} greens are sub-phases of another green (each of their "
                  "links is green in that one too); SUMO's actuated program cycles through every green and "
                  "max-pressure may pick them: --set env.greens=\"maximal\" leaves them out", file=sys.stderr)
    decisions = None
    if args.decisions_csv:
        from .outputs import DecisionLog
        try:
            decisions = DecisionLog(args.decisions_csv)
        except OSError as e:
            return fail(f"--decisions-csv {args.decisions_csv}: {e}")
    from .outputs import watchers
    rows_by_controller: dict[str, list[dict]] = {}
    for controller in controllers:
        started = time.perf_counter()

        def progress(row: dict, k: int, n: int) -> None:
            result = (f"CUT SHORT by a SUMO error after {row.get('decisions', '?')} decisions: {row['sim_error']}"
                      if row.get("sim_error") else
                      f"waiting {row['mean_waiting_time']:.2f} s/veh, queue {row['mean_queue']:.2f} veh"
                      + (f", network delay {row['mean_delay']:.2f} s/trip" if row.get("mean_delay", "") != "" else ""))
            print(f"{row['controller']}: episode {k}/{n} seed {row['seed']}: {result} "
                  f"({time.perf_counter() - started:.1f} s)", file=sys.stderr, flush=True)
        key = controller.name
        while key in rows_by_controller:  # the same controller named twice keeps both columns
            key += "'"
        try:
            rows_by_controller[key] = evaluate(cfg, controller, args.episodes, seed, progress,
                                               watch=watchers(videos.get(controller.name),
                                                              decisions.watch(key) if decisions else None),
                                               sumo_log_dir=args.sumo_log / file_safe(key) if args.sumo_log else None,
                                               guard_baselines=args.guard_baselines,
                                               tripinfo_dir=args.tripinfo / file_safe(key) if args.tripinfo else None,
                                               engine="libsumo" if args.gui else args.engine)
        except (ScenarioError, SimulationError, ValueError) as e:  # the user's files, SUMO refusing them, or a
            # controller that does not fit the junction (max-pressure:0+5 on a 4-phase signal)
            return fail(e)
    print(format_table(rows_by_controller))
    signals = format_signal_table(rows_by_controller)
    if signals:
        print("\nper signal, mean over episodes:\n" + signals)
    if args.json:  # first: the rows are the result, and a map or video that fails must not lose them
        args.json.write_text(json.dumps([r for rows in rows_by_controller.values() for r in rows], indent=1))
    if args.csv:
        from .outputs import write_signal_csv
        write_signal_csv(args.csv, rows_by_controller)
        print(f"per-signal figures: {args.csv}", file=sys.stderr)
    if decisions is not None:
        decisions.close()
        print(f"decisions: {args.decisions_csv} ({decisions.rows} rows)", file=sys.stderr)
    if args.tripinfo:
        print(f"tripinfo: {args.tripinfo}/<controller>/seed<N>.xml", file=sys.stderr)
    if args.map:
        from .netmap import draw_network_map
        try:
            episodes = f"{args.episodes} episode{'s' if args.episodes > 1 else ''}, seed" + (
                f"s {seed}..{seed + args.episodes - 1}" if args.episodes > 1 else f" {seed}")
            draw_network_map(load_scenario(cfg.scenario).net_file,
                             {name: signal_means(rows) for name, rows in rows_by_controller.items()}, args.map,
                             label="mean queue (halted vehicles on the signal's incoming lanes)",
                             title=f"Mean queue per signal over {episodes}"
                                   + (f" ({Path(cfg.source).name})" if cfg.source else ""))
        except (RuntimeError, OSError, ValueError) as e:
            return fail(f"--map {args.map}: {e}")
        print(f"map: {args.map}", file=sys.stderr)
    for name, video in videos.items():
        video.close()
        print(f"video: {video.path} ({video.codec}, {video.frames} frames of {name}'s first episode)", file=sys.stderr)
    cut = [r for rows in rows_by_controller.values() for r in cut_short(rows)]
    if cut:  # the table left them out; a script must not take the run for a clean one either
        print(f"error: {len(cut)} episode(s) cut short by a SUMO error and left out of the table; first: "
              f"{cut[0]['controller']} seed {cut[0]['seed']}: {cut[0]['sim_error']}", file=sys.stderr)
        return 1
    return 0

