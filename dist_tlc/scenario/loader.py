"""Resolve a scenario config into SUMO files, checking a user's network before SUMO sees it.

A user's files are parsed with the standard library so that a missing file, malformed XML, a
network without a traffic light, routes over edges the network does not have, or trips that
cannot be routed for their vehicle class (a network in parts that no road joins, a lane that
forbids the class) is one `ScenarioError` naming the file, not a SUMO traceback from inside a
worker process ("Vehicle '0' has no valid route" at reset, or an episode cut at the departure).
"""
from __future__ import annotations

import functools
import hashlib
import logging
import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, fields
from pathlib import Path

from ..config import EnvConfig, ScenarioConfig
from . import paper
from .programs import green_phases, select_greens

LOG = logging.getLogger("dist_tlc.scenario")


class ScenarioError(ValueError):
    """A scenario file is missing, malformed, or does not fit the network."""


@dataclass
class Scenario:
    """The files of one scenario. For the paper scenario the routes are drawn per episode seed."""

    net_file: Path
    tls_ids: list[str]  # the signals to control (agents), sorted; the others keep their programs
    route_files: list[Path] = field(default_factory=list)  # fixed routes (user scenarios)
    generated: ScenarioConfig | None = None  # set for the paper scenario: routes come from a seed
    extra_args: list[str] = field(default_factory=list)  # SUMO options from the sumocfg (its additional files too)
    begin: float = 0.0  # an episode simulates [begin, end) seconds of the day
    end: float = 1000.0
    sumocfg: Path | None = None  # the SUMO config the files came from, if any
    time_to_teleport: float | None = None  # the sumocfg's <time-to-teleport>, if it sets one (see teleport_time)

    @property
    def tls_id(self) -> str:
        """The first controlled signal (the only one in a single-signal scenario)."""
        return self.tls_ids[0]

    def routes_for_seed(self, seed: int, workdir: Path) -> list[Path]:
        if self.generated is None:
            return list(self.route_files)
        g = self.generated
        out = workdir / f"paper_seed{seed}.rou.xml"
        return [paper.write_paper_routes(out, seed, g.episode_seconds, g.arrival_rate, g.demand)]


def load_scenario(cfg: ScenarioConfig) -> Scenario:
    given = sumo_args_options(cfg.sumo_args)  # scenario.sumo_args, checked against SUMO's own option table
    given_additional = [str(_existing(Path(a), "additional file (scenario.sumo_args)"))
                        for a in given.pop("additional-files", "").split(",") if a]
    if cfg.kind == "paper":
        if cfg.arrival_rate <= 0:
            raise ScenarioError("scenario.arrival_rate = 0: the paper scenario would have no traffic")
        net = paper.paper_network(cfg.arm_length, cfg.speed_limit)
        begin = max(cfg.begin, 0.0)
        end = cfg.end if cfg.end >= 0 else begin + cfg.episode_seconds
        extra = ["--additional-files", ",".join(given_additional)] if given_additional else []
        return Scenario(net_file=net, tls_ids=[paper.TLS_ID], generated=cfg, begin=begin, end=end,
                        extra_args=extra + [arg for name, value in given.items() for arg in (f"--{name}", value)])
    sumocfg: _SumoConfig | None = None
    if cfg.sumocfg:
        sumocfg = _read_sumocfg(Path(cfg.sumocfg))
        net, routes, additional = sumocfg.net, sumocfg.routes, sumocfg.additional
    else:
        net = _existing(Path(cfg.net_file), "network (scenario.net_file)")
        routes = [_existing(Path(p.strip()), "route file (scenario.route_file)")
                  for p in cfg.route_file.split(",") if p.strip()]
        additional = []
    begin, end = episode_window(cfg, sumocfg)
    net_root = _parse(net)
    edges, tls_ids = _read_network(net, net_root)
    tls = _pick_signals(net, tls_ids, cfg.tls_ids, cfg.tls_id)
    roots = [_check_routes(r, edges) for r in routes]
    _check_departures(routes, roots, begin, end, cfg.sumocfg or cfg.route_file)
    additional = [*additional, *map(Path, given_additional)]
    extra_roots = [_parse(a) for a in additional]  # vehicle types may live there
    routes = _check_routability(net, net_root, routes, roots, cfg.skip_unroutable, extra_roots)
    extra = ["--additional-files", ",".join(map(str, additional))] if additional else []
    passed = dict(sumocfg.passed) if sumocfg is not None else {}
    overridden = [f"{name} {passed[name]} -> {value}" for name, value in given.items()
                  if name in passed and passed[name] != value]
    if overridden:
        _say_once(f"{sumocfg.path}: scenario.sumo_args overrides its " + ", ".join(overridden))
    passed.update(given)  # a key you set wins over the sumocfg (SUMO refuses an option given twice)
    extra += [arg for name, value in passed.items() for arg in (f"--{name}", value)]
    return Scenario(net_file=net, tls_ids=tls, route_files=routes, begin=begin, end=end, extra_args=extra,
                    sumocfg=sumocfg.path if sumocfg else None,
                    time_to_teleport=sumocfg.time_to_teleport if sumocfg else None)


# ------------------------------------------------------------------ a user's sumocfg: one rule
# Every value of a user's sumocfg is either used, or named in one line as not used; a value that
# overrides a config key, or that a config key overrides, is named too (docs/design.md, "Time window").
# A config key counts as set when it is not its default: a run's saved config.toml writes every key,
# so "written in the file" could not be told apart from "left alone" when a run is evaluated again.
MAX_WINDOW_S = 24 * 3600.0  # a sumocfg <end> further than this after <begin> is a "run until done" bound


def _say_once(message: str) -> None:
    """A warning line, once per process for the same text (the scenario is loaded many times)."""
    if message not in _said:
        _said.add(message)
        LOG.warning("%s", message)


_said: set[str] = set()


def _default(section: type, name: str):
    return next(f.default for f in fields(section) if f.name == name)


def episode_window(cfg: ScenarioConfig, sumocfg: "_SumoConfig | None" = None) -> tuple[float, float]:
    """[begin, end) of an episode. scenario.begin / scenario.end win when set (>= 0); else
    scenario.episode_seconds when set (not its default) ends the episode at begin + episode_seconds;
    else the sumocfg's <begin>/<end>, unless its end is more than MAX_WINDOW_S after its begin (sumo-rl's
    networks end at 100000 or 260000 s to mean "until done"), which is capped at begin +
    episode_seconds. Whenever the file's <time> and the config disagree, one line says which won."""
    f_begin, f_end = (sumocfg.begin, sumocfg.end) if sumocfg else (None, None)
    seconds, default_seconds = cfg.episode_seconds, _default(ScenarioConfig, "episode_seconds")
    said: list[str] = []
    begin = cfg.begin if cfg.begin >= 0 else (f_begin if f_begin is not None else 0.0)
    if cfg.begin >= 0 and f_begin is not None and f_begin != cfg.begin:
        said.append(f"scenario.begin = {cfg.begin:g} overrides its <begin> {f_begin:g}")
    if cfg.end >= 0:
        end = cfg.end
        if f_end is not None and f_end != cfg.end:
            said.append(f"scenario.end = {cfg.end:g} overrides its <end> {f_end:g}")
    elif seconds != default_seconds or f_end is None:
        end = begin + seconds
        if f_end is not None and f_end != end:
            said.append(f"scenario.episode_seconds = {seconds} overrides its <end> {f_end:g}")
    elif f_end - begin > MAX_WINDOW_S:
        end = begin + seconds
        said.append(f"its <end> {f_end:g} is {(f_end - begin) / 3600:.1f} h after the begin, more than "
                    f"{MAX_WINDOW_S / 3600:g} h: taken as 'until done' and capped at begin + scenario.episode_seconds "
                    f"({seconds}, its default; set scenario.episode_seconds, or scenario.end = {f_end:g} for all of it)")
    else:
        end = f_end
        if end - begin != seconds:
            said.append(f"its <end> {f_end:g} is used, not scenario.episode_seconds ({seconds} is its default; "
                        "set it, or scenario.end, to change the episode's length)")
    if end <= begin:
        first = "scenario.begin" if cfg.begin >= 0 else "the sumocfg's <begin>" if f_begin is not None else "0"
        last = "scenario.end" if cfg.end >= 0 else "the sumocfg's <end>"
        raise ScenarioError(f"the episode window [{begin:g}, {end:g}) s is empty: it begins at {first} and ends at "
                            f"{last}{f' ({sumocfg.path})' if sumocfg else ''}")
    if said:
        _say_once(f"{sumocfg.path}: the episode is [{begin:g}, {end:g}) s, {end - begin:g} s: " + "; ".join(said))
    return begin, end


def teleport_time(scenario: Scenario, env: EnvConfig) -> str:
    """SUMO's --time-to-teleport for this scenario: the sumocfg's <time-to-teleport> when it sets one
    and env.time_to_teleport is its default (300), else env.time_to_teleport; one line says which
    when they differ. (NetworkEnv passes --time-to-teleport itself: SUMO refuses an option given twice.)"""
    ours, default = env.time_to_teleport, _default(EnvConfig, "time_to_teleport")
    theirs = scenario.time_to_teleport
    if theirs is None or theirs == ours:
        return str(ours)
    if ours != default:
        _say_once(f"{scenario.sumocfg}: env.time_to_teleport = {ours} overrides its <time-to-teleport> {theirs:g}")
        return str(ours)
    _say_once(f"{scenario.sumocfg}: its <time-to-teleport> {theirs:g} is used, not env.time_to_teleport's default "
              f"{default} (set env.time_to_teleport to override it)")
    return f"{theirs:g}"


def _existing(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ScenarioError(f"{what} not found: {path}")
    return path.resolve()


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ScenarioError(f"{path} is not well-formed XML: {e}") from None


# A sumocfg's options (top level or in sections) and what dist_tlc does with each. The loader reads
# the files and the <time> window; every other option is passed to SUMO (file paths resolved against
# the sumocfg's folder, as SUMO resolves them), except the ones below: the env sets them itself for
# every episode (and SUMO refuses an option given twice), or they write outputs (every episode of
# every actor process would write over the same files). Those are named in one line.
_READ = {"net-file", "route-files", "additional-files", "begin", "end", "time-to-teleport"}
_DIST_TLC_SETS = {"seed", "random", "thread-rngs", "step-length", "waiting-time-memory", "remote-port", "num-clients",
                  "start", "quit-on-end", "delay"}  # the last three: evaluate --gui's sumo-gui
_DIST_TLC_SECTIONS = {"report", "configuration", "traci_server"}  # messages, logs, statistics; config files; TraCI
_OUTPUT_SECTIONS = {"output"}


@dataclass
class _SumoConfig:
    path: Path
    net: Path
    routes: list[Path]
    additional: list[Path]
    begin: float | None
    end: float | None
    time_to_teleport: float | None
    passed: dict[str, str]  # option -> value, for SUMO's command line


@functools.lru_cache(maxsize=1)
def sumo_options() -> tuple[dict[str, str], dict[str, tuple[str, str]]]:
    """SUMO's own option table (`sumo --save-template`): ({name or synonym: name}, {name: (section,
    type)}); empty when the sumo program cannot be run (then every option is passed as written)."""
    from .netconvert import sumo_binary
    with tempfile.TemporaryDirectory(prefix="dist_tlc_sumo_options_") as tmp:
        out = Path(tmp) / "template.xml"
        try:
            subprocess.run([sumo_binary("sumo"), "--save-template", str(out)], capture_output=True, timeout=60,
                           check=True)
            root = ET.parse(out).getroot()
        except (OSError, subprocess.SubprocessError, ET.ParseError, ImportError) as e:
            LOG.warning("could not read SUMO's option table (%s); a sumocfg's options are passed as written", e)
            return {}, {}
    names: dict[str, str] = {}
    info: dict[str, tuple[str, str]] = {}
    for section in root:
        for opt in section:
            info[opt.tag] = (section.tag, opt.get("type", ""))
            for alias in [opt.tag, *(opt.get("synonymes") or "").split()]:
                names.setdefault(alias, opt.tag)
    return names, info


def _read_sumocfg(path: Path) -> _SumoConfig:
    """The files, <time> window and other options of a .sumocfg (option names as SUMO knows them)."""
    root = _parse(_existing(path, "SUMO config (scenario.sumocfg)"))
    base = path.resolve().parent
    names, info = sumo_options()
    options: dict[str, str] = {}
    for el in root:  # an option at the top level, or one inside a section (<input>, <processing>, ...)
        for opt in ([el] if el.get("value") is not None and len(el) == 0 else list(el)):
            if not isinstance(opt.tag, str) or opt.get("value") is None:
                continue
            name = names.get(opt.tag, opt.tag)
            if names and opt.tag not in names:
                raise ScenarioError(f"{path}: <{opt.tag}> is not an option of SUMO (SUMO refuses the file too; "
                                    "`sumo --help` lists them)")
            options.setdefault(name, opt.get("value", "").strip())

    def values(name: str) -> list[str]:
        return [v.strip() for v in options.get(name, "").split(",") if v.strip()]

    nets = values("net-file")
    if len(nets) != 1:
        raise ScenarioError(f"{path}: expected exactly one <net-file value=...>, found {len(nets)}")
    routes = values("route-files")
    if not routes:
        raise ScenarioError(f"{path}: no <route-files value=...>; the scenario needs traffic")
    net = _existing(base / nets[0], f"network named in {path}")

    def time_of(name: str) -> float | None:
        found = values(name)
        if not found:
            return None
        try:
            return float(found[0])
        except ValueError:
            raise ScenarioError(f"{path}: <{name} value={found[0]!r}> is not a number of seconds") from None
    additional = [_existing(base / a, f"additional file named in {path}") for a in values("additional-files")]
    passed: dict[str, str] = {}
    ours: list[str] = []
    outputs: list[str] = []
    for name, value in options.items():
        section, kind = info.get(name, ("", ""))
        if name in _READ:
            continue
        if name in _DIST_TLC_SETS or section in _DIST_TLC_SECTIONS:
            ours.append(f"{name}={value}")
        elif section in _OUTPUT_SECTIONS or name.endswith("-output"):
            outputs.append(f"{name}={value}")
        else:
            passed[name] = ",".join(str((base / v.strip()).resolve()) for v in value.split(",") if v.strip()) \
                if kind == "FILE" and value else value
    said = []
    if passed:
        said.append("passed to SUMO: " + ", ".join(f"{k}={v}" for k, v in options.items() if k in passed))
    if ours:
        said.append("dist_tlc sets these itself (seed per episode, 1 s steps, its own log and statistics), "
                    "not used: " + ", ".join(ours))
    if outputs:
        said.append("outputs, not used (every episode of every actor would write over the same files; "
                    "`dist-tlc evaluate --sumo-log DIR` keeps SUMO's messages): " + ", ".join(outputs))
    if said:
        _say_once(f"{path}: " + "; ".join(said))
    return _SumoConfig(path, net, [_existing(base / r, f"route file named in {path}") for r in routes], additional,
                       time_of("begin"), time_of("end"), time_of("time-to-teleport"), passed)


_BOOL_WORDS = {"true", "false", "on", "off", "yes", "no", "1", "0", "x", "-"}
# options that have a dist_tlc key of their own: scenario.sumo_args names it instead
_KEYS_FOR = {"net-file": "scenario.net_file or scenario.sumocfg", "route-files": "scenario.route_file or scenario.sumocfg",
             "begin": "scenario.begin", "end": "scenario.end", "time-to-teleport": "env.time_to_teleport"}


def parse_sumo_args(args: list[str]) -> list[tuple[str, str, str]]:
    """scenario.sumo_args as SUMO reads a command line: (option as SUMO names it, value, its type)
    per option; '--name=value', a boolean option without a value (true) and synonyms are read as
    SUMO reads them. An option SUMO does not know, or one missing its value, is a ScenarioError."""
    names, info = sumo_options()
    out: list[tuple[str, str, str]] = []
    i = 0
    while i < len(args):
        token = args[i]
        if not token.startswith("-") or token in ("-", "--"):
            raise ScenarioError(f"scenario.sumo_args: {token!r} is not an option (after "
                                f"{args[i - 1] if i else 'nothing'!r}); give each option with its value: "
                                "[\"--scale\", \"1.5\"]")
        name, eq, value = token.lstrip("-").partition("=")
        if names and name not in names:
            raise ScenarioError(f"scenario.sumo_args: {token} is not an option of SUMO (`sumo --help` lists them)")
        name = names.get(name, name)
        kind = info.get(name, ("", ""))[1]
        i += 1
        if not eq:
            if kind == "BOOL":
                if i < len(args) and args[i].lower() in _BOOL_WORDS:
                    value, i = args[i], i + 1
                else:
                    value = "true"
            elif i < len(args):
                value, i = args[i], i + 1
            else:
                raise ScenarioError(f"scenario.sumo_args: {token} needs a value")
        out.append((name, value, kind))
    return out


def sumo_args_options(args: list[str]) -> dict[str, str]:
    """scenario.sumo_args checked: {option: value} for SUMO, or a ScenarioError naming the first one
    dist_tlc cannot pass: one it sets itself for every episode (SUMO refuses an option given twice),
    one a dist_tlc key holds (it names the key), or an output (every episode of every actor would
    write over the same file; `dist-tlc evaluate --tripinfo DIR` writes trip info per episode)."""
    if not args:
        return {}
    _, info = sumo_options()
    out: dict[str, str] = {}
    for name, value, kind in parse_sumo_args(args):
        section = info.get(name, ("", ""))[0]
        if name in _KEYS_FOR:
            raise ScenarioError(f"scenario.sumo_args: --{name} has a dist_tlc key: set {_KEYS_FOR[name]}")
        if name in _DIST_TLC_SETS or section in _DIST_TLC_SECTIONS:
            raise ScenarioError(f"scenario.sumo_args: dist_tlc sets --{name} itself (seed per episode, 1 s steps, "
                                "its own log and statistics; docs/design.md, 'A sumocfg's other options')")
        if section in _OUTPUT_SECTIONS or name.endswith("-output"):
            raise ScenarioError(f"scenario.sumo_args: --{name} is an output, which every episode of every actor "
                                "would write over; `dist-tlc evaluate --tripinfo DIR` writes SUMO's trip info per "
                                "episode, `--sumo-log DIR` its messages")
        if name in out and name != "additional-files":
            raise ScenarioError(f"scenario.sumo_args: --{name} is given twice (SUMO refuses that too)")
        if kind == "FILE" or name == "additional-files":
            value = ",".join(str(Path(v.strip()).expanduser().resolve()) for v in value.split(",") if v.strip())
        out[name] = f"{out[name]},{value}" if name in out else value
    return out


def resolve_sumo_args(args: list[str], base: Path) -> list[str]:
    """scenario.sumo_args with each file option's relative paths made relative to `base` (the config
    file's folder), as the config's other paths are; the list as it was if it does not parse (the
    scenario's loading names the problem)."""
    try:
        parsed = parse_sumo_args(args)
    except ScenarioError:
        return list(args)
    out: list[str] = []
    for name, value, kind in parsed:
        if kind == "FILE" or name == "additional-files":
            value = ",".join(v.strip() if Path(v.strip()).expanduser().is_absolute() else str((base / v.strip()).resolve())
                             for v in value.split(",") if v.strip())
        out += [f"--{name}", value]
    return out


def _read_network(net: Path, root: ET.Element) -> tuple[set[str], list[str]]:
    if root.tag != "net":
        raise ScenarioError(f"{net}: root element is <{root.tag}>, expected a SUMO network <net>")
    edges = {e.get("id", "") for e in root.iter("edge") if e.get("function") != "internal"}
    tls = sorted({t.get("id", "") for t in root.iter("tlLogic")})
    return edges, tls


def _pick_signals(net: Path, tls_ids: list[str], wanted_many: str, wanted_one: str) -> list[str]:
    """The signals to control: scenario.tls_ids ('all' or a list), else scenario.tls_id, else the only one."""
    if not tls_ids:
        raise ScenarioError(f"{net} has no traffic light (<tlLogic>); dist_tlc controls signalised junctions")
    if wanted_many and wanted_one:
        raise ScenarioError("set scenario.tls_ids or scenario.tls_id, not both")
    if wanted_many.strip() == "all":
        return list(tls_ids)
    wanted = [t.strip() for t in wanted_many.split(",") if t.strip()] or ([wanted_one] if wanted_one else [])
    if wanted:
        unknown = [t for t in wanted if t not in tls_ids]
        if unknown:
            key = "scenario.tls_ids" if wanted_many else "scenario.tls_id"
            raise ScenarioError(f"{net} has no traffic light {unknown[0]!r} ({key}); it has {tls_ids[:20]}"
                                f"{' ...' if len(tls_ids) > 20 else ''}")
        return sorted(set(wanted))
    if len(tls_ids) > 1:
        raise ScenarioError(f"{net} has {len(tls_ids)} traffic lights {tls_ids[:10]}; set scenario.tls_ids = \"all\" "
                            "to control every one, or list them (or scenario.tls_id for one)")
    return list(tls_ids)


_NOT_A_TIME = ("triggered", "containerTriggered", "now", "split", "begin")


def _check_departures(routes: list[Path], roots: list[ET.Element], begin: float, end: float, where: str) -> None:
    """An episode in which no vehicle can depart is an error, not a run of zeros. Vehicles and trips
    depart at `depart`; a flow spans [begin, end) (SUMO's defaults: 0 and 24 h)."""
    first, last, any_vehicle = float("inf"), float("-inf"), False
    for root in roots:
        for el in root:
            try:
                if el.tag in ("vehicle", "trip"):
                    raw = el.get("depart", "0")
                    if raw in _NOT_A_TIME:
                        return  # SUMO decides at run time
                    t0 = t1 = float(raw)
                elif el.tag == "flow":
                    t0, t1 = float(el.get("begin", "0")), float(el.get("end", "86400"))
                else:
                    continue
            except ValueError:
                return  # a time format we do not read (SUMO accepts h:m:s): SUMO decides
            any_vehicle = True
            if t1 >= begin and t0 < end:
                return
            first, last = min(first, t0), max(last, t1)
    span = f"departures span {first:g}-{last:g} s" if any_vehicle else "they define no vehicle, trip or flow"
    raise ScenarioError(f"no vehicle departs in the episode window [{begin:g}, {end:g}) s of {where} "
                        f"({', '.join(map(str, routes))}): {span}. Set scenario.begin / scenario.end (or the "
                        "sumocfg's <time><begin>/<end>) to a window with traffic")


def _check_routes(path: Path, edges: set[str]) -> ET.Element:
    root = _parse(path)
    used: list[str] = []
    for el in root.iter():
        if el.tag == "route" and el.get("edges"):
            used += el.get("edges", "").split()
        if el.tag in ("trip", "flow", "vehicle"):
            used += [el.get(k) for k in ("from", "to") if el.get(k)]
            used += (el.get("via") or "").split()
    unknown = sorted({e for e in used if e not in edges})
    if unknown:
        raise ScenarioError(f"{path} uses edges that the network does not have: {unknown[:5]}"
                            f"{' ...' if len(unknown) > 5 else ''} (is it the route file of another network?)")
    return root


# ------------------------------------------------------------------ routability of the demand
# SUMO routes a <trip> (and a <flow from= to=>) when the vehicle is inserted and stops with "has no
# valid route" when no path exists for the vehicle's class; an explicit <route edges=...> fails the
# same way when two consecutive edges are not connected. The check below decides this from the
# network's <connection>s and lane permissions, the way SUMO's router does (a class may use an edge
# when one of its lanes allows it, and a connection when its lanes allow it), on the XML already
# parsed: no sumolib net object, and reachability costs one strongly-connected-components pass per
# vehicle class plus a small search per distinct departure edge.
_DEFAULT_VCLASS = {"DEFAULT_VEHTYPE": "passenger", "DEFAULT_BIKETYPE": "bicycle", "DEFAULT_PEDTYPE": "pedestrian",
                   "DEFAULT_TAXITYPE": "taxi", "DEFAULT_RAILTYPE": "rail", "DEFAULT_CONTAINERTYPE": "ignoring"}
_VEHICLES = ("trip", "flow", "vehicle")
_SHOWN = 5  # unroutable definitions named in the error


def _permissions(el: ET.Element) -> tuple[bool, frozenset[str]]:
    """(is_allow_list, classes) from a lane's allow / disallow attributes."""
    if el.get("allow") is not None:
        return True, frozenset(el.get("allow", "").split())
    return False, frozenset((el.get("disallow") or "").split())


def _allows(perm: tuple[bool, frozenset[str]], vclass: str) -> bool:
    is_allow, classes = perm
    if is_allow:
        return "all" in classes or vclass in classes
    return "all" not in classes and vclass not in classes


class _RoadGraph:
    """Which edges a vehicle class may use and reach, from a parsed .net.xml."""

    def __init__(self, root: ET.Element):
        self.lane_perm: dict[str, tuple[bool, frozenset[str]]] = {}
        self.lanes: dict[str, list[str]] = {}  # normal edge -> its lane ids
        for edge in root.iter("edge"):
            normal = edge.get("function", "normal") == "normal"
            eid = edge.get("id", "")
            for lane in edge.iter("lane"):
                lid = lane.get("id", "")
                self.lane_perm[lid] = _permissions(lane)
                if normal:
                    self.lanes.setdefault(eid, []).append(lid)
        self.conns: dict[str, list[tuple[str, str, str, str]]] = {}  # from edge -> (to edge, from lane, to lane, via)
        for c in root.iter("connection"):
            f, t = c.get("from", ""), c.get("to", "")
            if f in self.lanes and t in self.lanes:
                self.conns.setdefault(f, []).append(
                    (t, f"{f}_{c.get('fromLane')}", f"{t}_{c.get('toLane')}", c.get("via") or ""))
        self._succ: dict[str, dict[str, set[str]]] = {}
        self._scc: dict[str, tuple[dict[str, int], list[set[int]]]] = {}
        self._reach: dict[tuple[str, int], set[int]] = {}

    def _lane_ok(self, lane: str, vclass: str) -> bool:
        perm = self.lane_perm.get(lane)
        return perm is None or _allows(perm, vclass)

    def usable(self, edge: str, vclass: str) -> bool:
        return any(self._lane_ok(l, vclass) for l in self.lanes.get(edge, ()))

    def successors(self, vclass: str) -> dict[str, set[str]]:
        succ = self._succ.get(vclass)
        if succ is None:
            succ = {e: set() for e in self.lanes if self.usable(e, vclass)}
            for f, conns in self.conns.items():
                if f not in succ:
                    continue
                for t, fl, tl, via in conns:
                    if t in succ and self._lane_ok(fl, vclass) and self._lane_ok(tl, vclass) \
                            and (not via or self._lane_ok(via, vclass)):
                        succ[f].add(t)
            self._succ[vclass] = succ
        return succ

    def _components(self, vclass: str) -> tuple[dict[str, int], list[set[int]]]:
        """Strongly connected components (iterative Tarjan) and the condensed graph's edges."""
        got = self._scc.get(vclass)
        if got is not None:
            return got
        succ = self.successors(vclass)
        index: dict[str, int] = {}
        low: dict[str, int] = {}
        comp: dict[str, int] = {}
        stack: list[str] = []
        on_stack: set[str] = set()
        counter = 0
        n_comp = 0
        for root in succ:
            if root in index:
                continue
            work = [(root, iter(succ[root]))]
            index[root] = low[root] = counter
            counter += 1
            stack.append(root)
            on_stack.add(root)
            while work:
                node, it = work[-1]
                for nxt in it:
                    if nxt not in index:
                        index[nxt] = low[nxt] = counter
                        counter += 1
                        stack.append(nxt)
                        on_stack.add(nxt)
                        work.append((nxt, iter(succ[nxt])))
                        break
                    if nxt in on_stack:
                        low[node] = min(low[node], index[nxt])
                else:
                    work.pop()
                    if work:
                        parent = work[-1][0]
                        low[parent] = min(low[parent], low[node])
                    if low[node] == index[node]:
                        while True:
                            member = stack.pop()
                            on_stack.discard(member)
                            comp[member] = n_comp
                            if member == node:
                                break
                        n_comp += 1
        dag: list[set[int]] = [set() for _ in range(n_comp)]
        for f, ts in succ.items():
            for t in ts:
                if comp[f] != comp[t]:
                    dag[comp[f]].add(comp[t])
        self._scc[vclass] = (comp, dag)
        return comp, dag

    def reaches(self, vclass: str, src: str, dst: str) -> bool:
        succ = self.successors(vclass)  # its keys: the edges the class may use
        if src not in succ or dst not in succ:
            return False
        if src == dst:
            return True
        comp, dag = self._components(vclass)
        key = (vclass, comp[src])
        seen = self._reach.get(key)
        if seen is None:  # every component reachable from src's, searched once per departure component
            seen = {comp[src]}
            todo = [comp[src]]
            while todo:
                for nxt in dag[todo.pop()]:
                    if nxt not in seen:
                        seen.add(nxt)
                        todo.append(nxt)
            self._reach[key] = seen
        return comp[dst] in seen

    def connected(self, vclass: str, edges: list[str]) -> bool:
        """An explicit route: every edge usable by the class and each one leading to the next."""
        succ = self.successors(vclass)
        return all(e in succ for e in edges) and all(b in succ[a] for a, b in zip(edges, edges[1:]))


def _vehicle_classes(roots: list[ET.Element]) -> dict[str, list[str]]:
    """type id -> the vehicle classes a vehicle of that type may get (several for a vTypeDistribution)."""
    classes = {k: [v] for k, v in _DEFAULT_VCLASS.items()}
    for root in roots:
        for vt in root.iter("vType"):
            classes[vt.get("id", "")] = [vt.get("vClass") or "passenger"]
    for root in roots:
        for dist in root.iter("vTypeDistribution"):
            members = [vt.get("id", "") for vt in dist.iter("vType")] + (dist.get("vTypes") or "").split()
            classes[dist.get("id", "")] = sorted({c for m in members for c in classes.get(m, ["passenger"])})
    return classes


def _unroutable(root: ET.Element, graph: _RoadGraph, classes: dict[str, list[str]]) -> tuple[list[tuple[ET.Element, str]], int]:
    """(unroutable vehicle definitions with why, number of definitions checked) of one route file."""
    routes = {r.get("id", ""): [r] for r in root.findall("route") if r.get("id")}
    for dist in root.findall("routeDistribution"):
        routes[dist.get("id", "")] = [r for r in dist.iter("route")]
    bad: list[tuple[ET.Element, str]] = []
    checked = 0
    for el in root:
        if el.tag not in _VEHICLES:
            continue
        vclasses = classes.get(el.get("type") or "DEFAULT_VEHTYPE", ["passenger"])
        if el.get("from") and el.get("to"):
            stops = [el.get("from", ""), *(el.get("via") or "").split(), el.get("to", "")]
            checked += 1
            for vc in vclasses:
                if not all(graph.reaches(vc, a, b) for a, b in zip(stops, stops[1:])):
                    via = f" via {' '.join(stops[1:-1])!r}" if len(stops) > 2 else ""
                    bad.append((el, f"from {stops[0]!r} to {stops[-1]!r}{via}, {vc}"))
                    break
            continue
        nested = [r for r in el.iter("route") if r.get("edges")] or \
                 [r for d in el.iter("routeDistribution") for r in d.iter("route")]
        candidates = nested or routes.get(el.get("route") or "", [])
        candidates = [r for r in candidates if r.get("edges")]
        if not candidates:  # fromJunction / fromTaz / fromXY, or a route defined elsewhere: SUMO's to judge
            continue
        checked += 1
        for vc in vclasses:
            broken = next((r for r in candidates if not graph.connected(vc, r.get("edges", "").split())), None)
            if broken is not None:
                edges = broken.get("edges", "").split()
                bad.append((el, f"route {' '.join(edges[:4])}{' ...' if len(edges) > 4 else ''} is not connected, {vc}"))
                break
    return bad, checked


def _check_routability(net: Path, net_root: ET.Element, routes: list[Path], roots: list[ET.Element], skip: bool,
                       extra_roots: list[ET.Element] = ()) -> list[Path]:
    """Refuse route files with vehicles that cannot be routed, or (skip) point at filtered copies.
    extra_roots: other parsed files (additional files) whose vehicle types the routes may use."""
    if not any(el.tag in _VEHICLES for root in roots for el in root):
        return routes
    graph = _RoadGraph(net_root)
    classes = _vehicle_classes([*roots, *extra_roots])
    out = []
    for path, root in zip(routes, roots):
        bad, checked = _unroutable(root, graph, classes)
        if not bad:
            out.append(path)
            continue
        shown = ", ".join(f"{el.get('id')!r} ({why})" for el, why in bad[:_SHOWN])
        more = f" and {len(bad) - _SHOWN} more" if len(bad) > _SHOWN else ""
        if not skip:
            raise ScenarioError(
                f"{path}: {len(bad)} of {checked} trips/flows/vehicles cannot be routed on {net.name} for their "
                f"vehicle class: {shown}{more}. No road leads from the departure to the arrival edge (a network "
                "in parts that no road joins, or a lane that forbids the class); fix the demand, or set "
                "scenario.skip_unroutable = true to drop them")
        filtered = _filtered_copy(path, root, [el for el, _ in bad])
        LOG.warning("%s: dropped %d of %d trips/flows/vehicles that cannot be routed on %s (%s%s); "
                    "the scenario uses %s", path, len(bad), checked, net.name, shown, more, filtered)
        out.append(filtered)
    return out


def _filtered_copy(path: Path, root: ET.Element, drop: list[ET.Element]) -> Path:
    """The route file without `drop`, written once under the temp folder, named by its content, so that
    every actor process of a run loads the same file and a reload reuses it."""
    for el in drop:
        root.remove(el)
    text = ET.tostring(root, encoding="unicode")
    digest = hashlib.sha256(f"{path}\n{text}".encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "dist_tlc_routes"
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{path.name.split('.')[0]}.{digest}.routable.rou.xml"
    if not out.is_file():
        tmp = out.with_name(f"{out.name}.{os.getpid()}.tmp")
        tmp.write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n")
        os.replace(tmp, out)  # atomic: actors loading at once never see half a file
    return out


def network_layout(scenario: Scenario, greens: str = "all") -> dict[str, tuple[list[str], list[str]]]:
    """tls id -> (green phase states, incoming lanes) of every controlled signal, from the network file;
    greens: which of a program's greens are actions (env.greens, programs.select_greens).

    The learner builds its model from this without starting a simulation; the env reads the same
    from libsumo, and a test checks that both agree.
    """
    root = _parse(scenario.net_file)
    logics: dict[str, ET.Element] = {}
    for t in root.iter("tlLogic"):
        logics.setdefault(t.get("id", ""), t)  # the first program of a signal, as libsumo lists it
    incoming: dict[str, set[str]] = {tls: set() for tls in scenario.tls_ids}
    # a connection is a controlled link when its index is one of its program's signals (SUMO ignores
    # indices past the state's length), and an index may hold the links of several lanes
    size = {tls: len(next(t.iter("phase")).get("state", "")) if next(t.iter("phase"), None) is not None else 0
            for tls, t in logics.items()}
    for c in root.iter("connection"):
        tl = c.get("tl")
        if tl in incoming and int(c.get("linkIndex", -1)) < size.get(tl, 0):
            incoming[tl].add(f"{c.get('from')}_{c.get('fromLane')}")
    out = {}
    for tls in scenario.tls_ids:
        if tls not in logics:
            raise ScenarioError(f"{scenario.net_file} has no traffic light {tls!r}")
        out[tls] = (select_greens(green_phases([p.get("state", "") for p in logics[tls].iter("phase")]), greens),
                    sorted(incoming[tls]))
    return out


def signal_layout(scenario: Scenario) -> tuple[list[str], list[str]]:
    """(green phase states, incoming lanes) of the first controlled signal (the only one of a
    single-signal scenario)."""
    return network_layout(scenario)[scenario.tls_id]
