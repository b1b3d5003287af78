"""Train a traffic-signal agent: one learner and N actor processes over ZeroMQ.

  dist-tlc train --config a3c_paper --workers 2 --max-minutes 30
  dist-tlc train --config smoke --debug            # one process, in-process transport
  dist-tlc train --resume runs/a3c-camera-20261213-101500        # continue from the last checkpoint
  dist-tlc train --config C --connect tcp://HOST:PORT --workers 4 # actors for a learner elsewhere

Exit status: 0 the run reached its budget (or was stopped) with a final checkpoint; 1 the run
started but could not make progress (an actor dies before its first decision at every start, or
no decision within transport.startup_timeout_seconds), with the reason and the actor's last error
on the final line, or a checkpoint could not be written (a full disk), one line; 2 bad input
(config, scenario files, SUMO refusing them, ports, a --run-dir that holds another run, a
--resume whose checkpoints belong to another run or config), one line; 130 Ctrl-C (SIGINT) and
143 SIGTERM, both after a final checkpoint (a second signal stops at once).
"""
from __future__ import annotations

import argparse
import errno
import signal
import sys


from dist_tlc.config import ConfigError, describe, load_config, parse_overrides
from dist_tlc.env import SimulationError
from dist_tlc.rundir import CheckpointError
from dist_tlc.scenario import ScenarioError
from dist_tlc.transport import TransportError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", help="TOML config (see configs/); defaults if omitted")
    ap.add_argument("--workers", type=int, help="actor processes (overrides train.workers)")
    ap.add_argument("--algo", choices=["a3c", "apex"], help="overrides train.algo")
    ap.add_argument("--debug", action="store_true", help="learner + one actor in this process, deterministic")
    ap.add_argument("--max-steps", type=int, help="stop after this many decisions over all actors")
    ap.add_argument("--max-minutes", type=float, help="stop after this many wall-clock minutes")
    ap.add_argument("--seed", type=int, help="overrides train.seed")
    ap.add_argument("--run-dir", help="run directory (default: runs/<algo>-<obs>-<time>)")
    ap.add_argument("--resume", metavar="RUN_DIR", help="continue the run in RUN_DIR from its last checkpoint")
    ap.add_argument("--connect", metavar="tcp://HOST:PORT", help="start only actors, for the learner at HOST:PORT")
    ap.add_argument("--actor-id-offset", type=int, default=0, help="with --connect: id of the first actor here")
    ap.add_argument("--total-actors", type=int, default=0,
                    help="with --connect: actors of the whole run on all hosts, for Ape-X's epsilon ladder "
                         "(default: actor-id-offset + workers)")
    ap.add_argument("--insecure", action="store_true", help="allow a non-loopback bind without CURVE keys")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override a config key")
    ap.add_argument("--help-config", action="store_true", help="list every config key with its default and meaning")
    args = ap.parse_args(argv)
    if args.help_config:
        print(describe())
        return 0
    try:
        overrides = parse_overrides(args.set)
        given_by = {key: "--set" for key in overrides}  # an error in a value names the flag that gave it
        for flag, key in (("workers", "train.workers"), ("algo", "train.algo"), ("max_steps", "train.max_steps"),
                          ("max_minutes", "train.max_minutes"), ("seed", "train.seed")):
            if getattr(args, flag) is not None:
                overrides[key] = getattr(args, flag)
                given_by[key] = "--" + flag.replace("_", "-")
        if args.insecure:
            overrides["transport.insecure"] = True
        config_path = args.config
        from pathlib import Path
        if args.resume and not Path(args.resume).is_dir():
            raise ConfigError(f"--resume {args.resume}: the directory does not exist")
        if args.resume and not config_path:
            config_path = Path(args.resume) / "config.toml"
            if not config_path.is_file():
                raise ConfigError(f"--resume {args.resume}: no config.toml there, so it is not a run directory "
                                  "(--config names the config to resume with)")
        cfg = load_config(config_path, overrides, overrides_from=given_by)
        if not args.debug:  # actor processes to come: their fork server imports while this process does
            from dist_tlc import procs
            procs.start_early()
        from dist_tlc import wiring
        if args.connect:
            wiring.run_remote_actors(cfg, args.connect, cfg.train.workers, args.actor_id_offset,
                                     total_actors=args.total_actors)
            return 0
        cfg, rundir, resume = wiring.open_run(cfg, args.run_dir, args.resume)
        if args.debug:
            learner = wiring.run_debug(cfg, rundir, resume)
        else:
            learner = wiring.run_distributed(cfg, cfg.train.workers, rundir, resume)
        print(f"run directory: {rundir.path}")
        if learner.failure:  # the run started but could not make progress: never report it as done
            print(f"error: {learner.failure}", file=sys.stderr)
            return 1
        if learner.stopped_by:  # SIGTERM / Ctrl-C: stopped after a final checkpoint
            print(f"{'interrupted' if learner.stopped_by == 'SIGINT' else 'terminated'} ({learner.stopped_by}); "
                  f"continue with --resume {rundir.path}", file=sys.stderr)
            return 128 + signal.Signals[learner.stopped_by].value
        return 0
    except CheckpointError as e:  # the run had started: the earlier checkpoints are intact
        print(f"error: {e}", file=sys.stderr)
        return 1
    except (ConfigError, ScenarioError, SimulationError, TransportError, FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a CSV or log line that no longer fits: one line, not a traceback
        if e.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        print(f"error: {e} (disk full; the checkpoints written so far are intact)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
