#!/usr/bin/env python
"""Evaluate controllers on K scenario seeds and print one comparison table.

    python launch/evaluate.py --config configs/paper_baselines.toml \
        --controller fixed-time --controller actuated,max-pressure --episodes 10 --seed 1000000

Progress goes to stderr, the table to stdout, rows (one per episode) to --json. A bad config
or scenario (SUMO refusing it included) is one line on stderr and exit code 2. An episode cut
short by a SUMO error is left out of the table, named under it, and makes the exit code 1.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


from dist_tlc.config import ConfigError, load_config, parse_overrides
from dist_tlc.env import SimulationError
from dist_tlc.episodes import (cut_short, evaluate, format_signal_table, format_table, make_controller,
                               registered_controllers, signal_means)
from dist_tlc.scenario import ScenarioError, load_scenario


def fail(error: Exception) -> int:
    print(f"error: {error}".replace("\n", " "), file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="TOML config (default: built-in defaults)")
    ap.add_argument("--controller", action="append", required=True,
                    help=f"controller spec, repeatable or comma-separated: {', '.join(registered_controllers())}")
    ap.add_argument("--episodes", type=int, default=5, help="episodes per controller (default 5)")
    ap.add_argument("--seed", type=int, default=None,
                    help="first scenario seed (default: train.eval_seed, which training never uses)")
    ap.add_argument("--json", type=Path, help="write the rows (a list of dicts) to this file")
    ap.add_argument("--map", type=Path, metavar="OUT.png",
                    help="draw the network with each controlled junction coloured by its mean queue, one panel "
                         "per controller")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a config value, e.g. --set scenario.episode_seconds=600")
    args = ap.parse_args(argv)
    specs = [s.strip() for item in args.controller for s in item.split(",") if s.strip()]
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    try:
        cfg = load_config(args.config, parse_overrides(args.set))
        load_scenario(cfg.scenario)  # a user's broken files fail here, before any episode
        controllers = [make_controller(spec, cfg) for spec in specs]
    except (ConfigError, ScenarioError, ValueError, NotImplementedError, FileNotFoundError) as e:
        return fail(e)
    seed = cfg.train.eval_seed if args.seed is None else args.seed
    rows_by_controller: dict[str, list[dict]] = {}
    for controller in controllers:
        started = time.perf_counter()

        def progress(row: dict, k: int, n: int) -> None:
            result = (f"CUT SHORT by a SUMO error after {row.get('decisions', '?')} decisions: {row['sim_error']}"
                      if row.get("sim_error") else
                      f"waiting {row['mean_waiting_time']:.2f} s/veh, queue {row['mean_queue']:.2f} veh")
            print(f"{row['controller']}: episode {k}/{n} seed {row['seed']}: {result} "
                  f"({time.perf_counter() - started:.1f} s)", file=sys.stderr, flush=True)
        key = controller.name
        while key in rows_by_controller:  # the same controller named twice keeps both columns
            key += "'"
        try:
            rows_by_controller[key] = evaluate(cfg, controller, args.episodes, seed, progress)
        except (ScenarioError, SimulationError, ValueError) as e:  # the user's files, SUMO refusing them, or a
            # controller that does not fit the junction (max-pressure:0+5 on a 4-phase signal)
            return fail(e)
    print(format_table(rows_by_controller))
    signals = format_signal_table(rows_by_controller)
    if signals:
        print("\nper signal, mean over episodes:\n" + signals)
    if args.map:
        from dist_tlc.tools.netmap import draw_network_map
        draw_network_map(load_scenario(cfg.scenario).net_file,
                         {name: signal_means(rows) for name, rows in rows_by_controller.items()}, args.map,
                         label="mean queue (vehicles)")
        print(f"map: {args.map}", file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps([r for rows in rows_by_controller.values() for r in rows], indent=1))
    cut = [r for rows in rows_by_controller.values() for r in cut_short(rows)]
    if cut:  # the table left them out; a script must not take the run for a clean one either
        print(f"error: {len(cut)} episode(s) cut short by a SUMO error and left out of the table; first: "
              f"{cut[0]['controller']} seed {cut[0]['seed']}: {cut[0]['sim_error']}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
