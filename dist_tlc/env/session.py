"""One env's SUMO session: which backend it runs on, SUMO's arguments, start / load / close.

libsumo holds one simulation per process: the first env takes it (the slot), and while it is open
every further env runs its own `sumo` over TraCI (a child process and a socket; docs/python_api.md).
env.engine = "isolated" gives each episode a fresh SUMO process of its own instead. `use_traci()`
rebinds the slot's handle from libsumo to traci for the whole process (sumo-gui). The env reads
SUMO through `Session.sumo` and nothing here knows what an episode measures.
"""
from __future__ import annotations

import contextlib
import io
import itertools
import logging
import os
import subprocess
import sys
from pathlib import Path
from typing import Any, Iterator

import libsumo
import traci  # the extra envs' backend (libsumo imports it already)

from ..config import EnvConfig
from ..scenario import Scenario
from ..scenario.loader import teleport_time
from ..scenario.netconvert import sumo_binary
from .errors import SimulationError

_SUMO_DEFAULT_RNGS = 64  # SUMO's --thread-rngs default
_owner: "Session | None" = None  # the session that holds the slot (None: free)
_started = False  # the slot's simulation was started: the next owner loads its episode into it
_binary = "sumo"  # what libsumo.start runs: libsumo ignores it; traci (use_traci, the extra envs) starts this program
_labels = itertools.count()  # TraCI connection labels of the extra envs
# a failed SUMO command / SUMO gone, raised by either backend (libsumo's classes are not traci's)
TRACI_ERRORS = (libsumo.TraCIException, traci.TraCIException)
SUMO_ERRORS = (*TRACI_ERRORS, libsumo.FatalTraCIError, traci.FatalTraCIError)
LOG = logging.getLogger("dist_tlc.env")


def sumo_args(scenario: Scenario, cfg: EnvConfig, seed: int, workdir: Path, *, sumo_log_dir: Path | None = None,
              tripinfo_dir: Path | None = None, network_load: bool = False, n_rngs: int = 0,
              additional: Path | None = None) -> list[str]:
    """SUMO's arguments for the episode of `seed` (its routes are written into `workdir` when the
    scenario draws them); network_load: the load that only reads the network (at construction, and
    at close with a sumo_log_dir), whose log is network.log. n_rngs: one random stream per lane when
    the network has more lanes than SUMO's default generators; additional: one more additional file
    (the actuated program), joined to the scenario's own (SUMO refuses an option given twice)."""
    routes = scenario.routes_for_seed(seed, workdir)
    args = ["-n", str(scenario.net_file), "-r", ",".join(map(str, routes)),
            "--seed", str(seed), "--no-step-log", "true", "--no-warnings", str(sumo_log_dir is None).lower(),
            "--duration-log.disable", "true",
            "--log", str(workdir / "sumo.log" if sumo_log_dir is None else
                         sumo_log_dir / ("network.log" if network_load else f"seed{seed}.log")),
            "--time-to-teleport", teleport_time(scenario, cfg),
            "--waiting-time-memory", "1000000",  # waiting time accumulates over the whole trip
            # SUMO's per-trip statistics, read at the episode's end; cheaper than a tripinfo device
            # (--tripinfo-output), which costs ~25% of a step here; SUMO prints them at each load
            "--duration-log.statistics", "true",
            "--begin", f"{scenario.begin:g}", "--step-length", "1"]
    if tripinfo_dir is not None and not network_load:
        args += ["--tripinfo-output", str(tripinfo_dir / f"seed{seed}.xml"),
                 "--tripinfo-output.write-unfinished", "true"]
    if n_rngs > _SUMO_DEFAULT_RNGS:
        args += ["--thread-rngs", str(n_rngs)]  # one random stream per lane: see NetworkEnv._read_static
    extra = list(scenario.extra_args)
    if additional is not None:
        if "--additional-files" in extra:
            i = extra.index("--additional-files") + 1
            extra[i] = f"{extra[i]},{additional}"
        else:
            extra += ["--additional-files", str(additional)]
    return args + extra


class Session:
    """One env's handle on SUMO (`sumo`), bound once when it is made: the module handle (libsumo,
    traci after use_traci) for the first env of the process, else a TraCI connection to a SUMO of
    its own (made by the first `load`); under engine "isolated" a fresh SUMO process per load."""

    def __init__(self, name: str, isolated: bool = False):
        global _owner
        self.name = name  # what the one line about the TraCI fallback calls the holder of libsumo
        self.isolated = isolated
        self.sumo: Any = None
        self.label = ""  # the TraCI connection's label ("": the slot)
        if isolated:
            self.label = f"dist_tlc_iso{next(_labels)}"
        elif _owner is None:
            _owner = self
            self.sumo = libsumo
        else:
            self.label = f"dist_tlc_env{next(_labels)}"
            _say_traci_once(_owner)

    @property
    def holds_libsumo(self) -> bool:
        """This session has the process's slot (libsumo, or traci after use_traci)."""
        return _owner is self

    def load(self, args: list[str], workdir: Path, files: str) -> Any:
        """Start SUMO with `args`, or load them into the running SUMO; returns the handle. A SUMO
        that refuses them is a SimulationError naming `files` and, over TraCI, SUMO's own words."""
        global _started
        try:
            with _stdout_to_log(workdir / "sumo.stdout"):  # SUMO prints its statistics at each load
                if self.isolated:  # every load a fresh SUMO of its own
                    if self.sumo is not None:
                        _close_traci(self.sumo)
                        self.sumo = None
                    self.sumo = _start_isolated(args, self.label, workdir)
                elif self.label:  # its own SUMO (the child process inherits this stdout)
                    if self.sumo is None:
                        self.sumo = _start_traci(args, self.label)
                    else:
                        self.sumo.load(args)
                elif _started:
                    self.sumo.load(args)
                else:
                    self.sumo.start(_binary.split("\0") + args)
                    _started = True
                if self.label:  # over TraCI SUMO reads the files after the connection: make it say so now
                    self.sumo.simulation.getTime()
        except SUMO_ERRORS as e:
            proc = getattr(self.sumo, "_process", None) if self.label else None
            if proc is not None:  # let SUMO finish writing its log before reading why it quit
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
            why = _sumo_errors(args) if self.label else ""
            raise SimulationError(f"SUMO could not load {files}: {why or e or type(e).__name__}") from e
        return self.sumo

    def close(self) -> None:
        """Free the slot for the next env made, or end this session's own SUMO (which writes out
        its last episode's log as it exits)."""
        global _owner
        if _owner is self:
            _owner = None  # the next env made takes libsumo
        elif self.sumo is not None:
            _close_traci(self.sumo)

    def __getstate__(self) -> dict[str, Any]:
        """A copy for another process: not its simulation (the libsumo module or a TraCI connection
        cannot travel); the copy holds no slot and closes nothing."""
        state = self.__dict__.copy()
        state["sumo"] = None
        return state


def _start_traci(args: list[str], label: str) -> Any:
    """A SUMO child process of its own, over a TraCI connection: an env made while another holds
    libsumo. traci.start would wait 1 s before its second try to connect (SUMO is not listening
    yet when it tries first) and start SUMO again on 60 more ports when SUMO cannot load its files;
    here: tries every 10 ms for up to 60 s while SUMO loads, and one clear error if SUMO exits (a
    port taken before SUMO could listen: _launch). The connection stays out of traci's module-level
    default (no switch)."""
    cmd = _binary.split("\0")
    cmd[0] = sumo_binary(cmd[0])
    return _launch(cmd + args, args, label)


PORT_TRIES = 5  # SUMOs started on another free port when the one given was taken before SUMO bound it
_PORT_TAKEN = "Address already in use"  # SUMO's log when it cannot listen on its --remote-port


def _launch(cmd: list[str], args: list[str], label: str, cwd: Path | None = None) -> Any:
    """SUMO `cmd` listening on a free TraCI port, connected. A free port is free when the kernel is
    asked (sumolib's getFreeSocketPort), not when SUMO binds it a moment later, so two processes
    starting SUMO at once can be given the same one. Then one SUMO cannot listen (its log says
    'Address already in use') and is started again on another port, up to PORT_TRIES times; and a
    connection that reached the other process's SUMO on that port (its --log is not this one's) is
    never driven: dropped, and this SUMO started again too. The other process then fails loudly
    (its SUMO took a stranger's connection), instead of both running one simulation."""
    from sumolib.miscutils import getFreeSocketPort
    log = args[args.index("--log") + 1] if "--log" in args else None
    for attempt in range(1, PORT_TRIES + 1):
        port = getFreeSocketPort()
        proc = subprocess.Popen(cmd + ["--remote-port", str(port)], cwd=cwd)
        try:
            conn = _connect(proc, port, label)
        except (traci.TraCIException, traci.FatalTraCIError):
            if attempt < PORT_TRIES and _PORT_TAKEN in _sumo_errors(args):
                continue
            raise
        try:
            ours = log is None or conn.simulation.getOption("log") == log
        except SUMO_ERRORS:  # SUMO reads its files once connected: one that cannot load them quits here,
            return conn      # and the caller's first command says so, with SUMO's log (Session.load)
        if ours:
            return conn
        conn._socket.close()  # another process's SUMO: no close command, which would end its run cleanly
        traci.connection._connections.pop(label, None)  # the label is free for the next try
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    raise SimulationError(f"SUMO could not get a TraCI port of its own in {PORT_TRIES} tries: each one it was "
                          "given was taken by another process's SUMO before it could listen")


def _connect(proc: subprocess.Popen, port: int, label: str) -> Any:
    """A TraCI connection to the SUMO `proc` started listening on `port`, tried every 10 ms for up to
    60 s; SUMO ended if it cannot be had."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # traci prints each retry
            return traci.connect(port, numRetries=6000, proc=proc, waitBetweenRetries=0.01, label=label)
    except BaseException:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        raise


# the isolated engine's launcher: address randomisation off for this process and what it executes
# (the personality survives exec), then SUMO itself; a Python child, so no preexec_fn in a parent
# that may run threads (zmq, torch)
_NO_ASLR = ("import ctypes, os, sys\n"
            "try:\n    ctypes.CDLL(None).personality(0x0040000)  # ADDR_NO_RANDOMIZE\n"
            "except (OSError, AttributeError):\n    pass  # not Linux: randomisation stays on\n"
            "os.execv(sys.argv[1], sys.argv[1:])")


def _start_isolated(args: list[str], label: str, workdir: Path) -> Any:
    """One episode's own SUMO for env.engine = "isolated": a fresh process with address randomisation
    off, run in the env's workdir with the network and route files under fixed names there, so that
    its memory layout depends on nothing but its inputs (not on where the files are, nor on what the
    driving process did), over a TraCI connection."""
    args = list(args)
    for flag, stem in (("-n", "net"), ("-r", "routes")):
        i = args.index(flag) + 1
        names = []
        for k, path in enumerate(args[i].split(",")):
            link = workdir / f"{stem}{k}.xml"
            if link.is_symlink() or link.exists():
                link.unlink()
            link.symlink_to(Path(path).resolve())
            names.append(link.name)
        args[i] = ",".join(names)
    return _launch([sys.executable, "-c", _NO_ASLR, sumo_binary("sumo"), *args], args, label, cwd=workdir)


def _sumo_errors(args: list[str]) -> str:
    """The error lines a SUMO child wrote to its --log before it quit (its own words for what failed)."""
    try:
        log = Path(args[args.index("--log") + 1])
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.startswith("Error:")]
    except (ValueError, IndexError, OSError):
        return ""
    return "; ".join(lines[-3:])


def _close_traci(conn: Any) -> None:
    """End an extra env's connection and its SUMO process (SUMO writes its log out as it exits)."""
    try:
        conn.close()
    except Exception:  # SUMO already gone or the socket broken: make sure the process ends too
        proc = getattr(conn, "_process", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()


def _say_traci_once(holder: Session) -> None:
    global _said_traci
    if not _said_traci:
        _said_traci = True
        LOG.warning("dist_tlc: libsumo runs one simulation per process and another env (%s) holds it: this env "
                    "and any further one open beside it run their own SUMO over TraCI, %s; close the other env "
                    "first to stay on libsumo", holder.name, _TRACI_COST)


_said_traci = False
_TRACI_COST = "which is slower (a socket round trip per SUMO call: about 3x libsumo's step time on the paper junction)"


def use_traci(binary: str = "sumo-gui") -> None:
    """Drive SUMO through TraCI instead of libsumo from now on, in this process: a SUMO program
    (`sumo-gui` to watch an agent in SUMO's own window) over a socket. The API is the same, the
    episodes too (a test checks), only slower. Call before the first env is made."""
    global libsumo, _binary
    if _started:
        raise RuntimeError("use_traci() must come before the first simulation of the process")
    libsumo = traci  # noqa: F811 - the slot's handle on SUMO, rebound deliberately (the extra envs run _binary too)
    path = sumo_binary(binary)
    if binary.startswith("sumo-gui"):
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise SimulationError("sumo-gui needs a display and DISPLAY is not set (over ssh: ssh -X; headless: "
                                  "evaluate --video OUT.mp4 records what the agents see)")
        _binary = f"{path}\0--start\0--quit-on-end\0--delay\0100"
    else:
        _binary = path


@contextlib.contextmanager
def _stdout_to_log(path: Path) -> Iterator[None]:
    """File descriptor 1 to `path` for a libsumo call that prints (SUMO writes to the C stdout)."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no stdout at all: nothing to keep clean
        yield
        return
    try:
        with open(path, "ab") as f:
            os.dup2(f.fileno(), 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
