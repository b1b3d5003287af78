"""The env's SUMO session alone (env/session.py): SUMO's arguments from a scenario and a config, and
which backend a session gets, without a simulation (the episodes on both backends:
tests/test_multi_env.py, tests/test_watch.py)."""
from __future__ import annotations

import copy
import logging
from pathlib import Path

import pytest

from dist_tlc.config import EnvConfig
from dist_tlc.scenario import Scenario

pytestmark = pytest.mark.sumo  # session.py imports libsumo (nothing here starts SUMO)


def files_scenario(extra: list[str] | None = None) -> Scenario:
    return Scenario(net_file=Path("/nets/a.net.xml"), tls_ids=["A"],
                    route_files=[Path("/nets/a.rou.xml"), Path("/nets/b.rou.xml")], extra_args=extra or [],
                    begin=3600.0, end=7200.0)


def value(args: list[str], flag: str) -> str:
    assert args.count(flag) == 1, f"{flag} given {args.count(flag)} times (SUMO refuses an option twice)"
    return args[args.index(flag) + 1]


def test_the_arguments_name_the_files_seed_and_begin_and_log_to_the_workdir(tmp_path):
    from dist_tlc.env.session import sumo_args
    args = sumo_args(files_scenario(), EnvConfig(), 7, tmp_path)
    assert value(args, "-n") == "/nets/a.net.xml"
    assert value(args, "-r") == "/nets/a.rou.xml,/nets/b.rou.xml"
    assert value(args, "--seed") == "7" and value(args, "--begin") == "3600" and value(args, "--step-length") == "1"
    assert value(args, "--log") == str(tmp_path / "sumo.log") and value(args, "--no-warnings") == "true"
    assert value(args, "--time-to-teleport") == "300" and value(args, "--waiting-time-memory") == "1000000"
    assert "--tripinfo-output" not in args and "--thread-rngs" not in args and "--additional-files" not in args


def test_a_log_dir_keeps_warnings_and_one_log_per_seed_and_tripinfo_skips_the_network_load(tmp_path):
    from dist_tlc.env.session import sumo_args
    logs, trips = tmp_path / "logs", tmp_path / "trips"
    args = sumo_args(files_scenario(), EnvConfig(), 4, tmp_path, sumo_log_dir=logs, tripinfo_dir=trips)
    assert value(args, "--log") == str(logs / "seed4.log") and value(args, "--no-warnings") == "false"
    assert value(args, "--tripinfo-output") == str(trips / "seed4.xml")
    assert value(args, "--tripinfo-output.write-unfinished") == "true"
    load = sumo_args(files_scenario(), EnvConfig(), 0, tmp_path, sumo_log_dir=logs, tripinfo_dir=trips,
                     network_load=True)
    assert value(load, "--log") == str(logs / "network.log") and "--tripinfo-output" not in load


def test_one_random_stream_per_lane_only_past_sumos_default_count(tmp_path):
    from dist_tlc.env.session import sumo_args
    assert "--thread-rngs" not in sumo_args(files_scenario(), EnvConfig(), 0, tmp_path, n_rngs=64)
    assert value(sumo_args(files_scenario(), EnvConfig(), 0, tmp_path, n_rngs=65), "--thread-rngs") == "65"


def test_the_actuated_program_joins_the_scenarios_additional_files(tmp_path):
    from dist_tlc.env.session import sumo_args
    actuated = tmp_path / "actuated.add.xml"
    alone = sumo_args(files_scenario(), EnvConfig(), 0, tmp_path, additional=actuated)
    assert value(alone, "--additional-files") == str(actuated)
    theirs = files_scenario(["--additional-files", "/nets/detectors.add.xml", "--lateral-resolution", "0.8"])
    joined = sumo_args(theirs, EnvConfig(), 0, tmp_path, additional=actuated)
    assert value(joined, "--additional-files") == f"/nets/detectors.add.xml,{actuated}"
    assert joined[-2:] == ["--lateral-resolution", "0.8"], "the scenario's options come last, as given"
    assert theirs.extra_args[1] == "/nets/detectors.add.xml", "the scenario is not changed"


def test_the_first_session_holds_libsumo_the_next_go_over_traci_and_closing_frees_it(caplog, monkeypatch):
    from dist_tlc.env import session
    if session._owner is not None:
        pytest.skip("an env of this process holds libsumo")
    monkeypatch.setattr(session, "_said_traci", False)  # as in a fresh process
    first = session.Session("a.net.xml")
    try:
        with caplog.at_level(logging.WARNING, logger="dist_tlc.env"):
            second, third = session.Session("b.net.xml"), session.Session("c.net.xml")
        assert first.holds_libsumo and first.sumo is session.libsumo and first.label == ""
        for other in (second, third):  # no SUMO of their own until their first load
            assert not other.holds_libsumo and other.sumo is None and other.label.startswith("dist_tlc_env")
        assert second.label != third.label
        lines = [r.getMessage() for r in caplog.records if "over TraCI" in r.getMessage()]
        assert len(lines) == 1 and "a.net.xml" in lines[0], "one line, naming the holder"
        iso = session.Session("d.net.xml", isolated=True)
        assert not iso.holds_libsumo and iso.sumo is None and iso.label.startswith("dist_tlc_iso")
        travelled = copy.copy(first)  # what a vector env's get_attr sends to another process
        assert travelled.sumo is None and first.sumo is session.libsumo
        travelled.close()
        assert first.holds_libsumo and not travelled.holds_libsumo, "a copy's close frees nothing"
    finally:
        first.close()
    assert session._owner is None
    after = session.Session("e.net.xml")
    try:
        assert after.holds_libsumo, "closing the holder freed libsumo"
    finally:
        after.close()
    assert session._owner is None


# ------------------------------------------------------------------ a TraCI port two processes were given
def _sumo_cmd(tmp_path: Path, name: str) -> tuple[list[str], list[str]]:
    from dist_tlc.scenario.netconvert import sumo_binary
    root = Path(__file__).resolve().parent.parent
    args = ["-c", str(root / "configs" / "nets" / "grid2x2" / "grid2x2.sumocfg"), "--no-step-log", "true",
            "--log", str(tmp_path / f"{name}.log")]
    return [sumo_binary("sumo"), *args], args


def _bound(port: int) -> bool:
    import socket
    s = socket.socket()
    try:
        s.bind(("localhost", port))
        return False
    except OSError:
        return True
    finally:
        s.close()


@pytest.mark.parametrize("holder", ["a socket", "another process's SUMO"])
def test_a_port_taken_before_sumo_listens_is_tried_again_and_never_drives_a_strangers_sumo(tmp_path, monkeypatch, holder):
    """getFreeSocketPort's port taken before our SUMO binds it: by a socket (our SUMO cannot listen:
    started again on another port), or by another process's SUMO already listening there (our
    connection reaches it first: dropped, not driven). Either way the session drives its own SUMO."""
    import socket
    import subprocess
    import time

    import sumolib.miscutils

    from dist_tlc.env import session
    taken = sumolib.miscutils.getFreeSocketPort()
    ports = iter([taken])
    real = sumolib.miscutils.getFreeSocketPort
    monkeypatch.setattr(sumolib.miscutils, "getFreeSocketPort", lambda: next(ports, None) or real())
    blocker, stranger = None, None
    if holder == "a socket":
        blocker = socket.socket()
        blocker.bind(("localhost", taken))  # bound, not listening: a connection is refused, SUMO cannot bind
    else:
        cmd, _ = _sumo_cmd(tmp_path, "stranger")
        stranger = subprocess.Popen(cmd + ["--remote-port", str(taken)])
        deadline = time.monotonic() + 30
        while not _bound(taken) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert _bound(taken), "the stranger's SUMO never listened"
    _, args = _sumo_cmd(tmp_path, "ours")
    conn = session._start_traci(args, "test_port_taken")
    try:
        assert conn.simulation.getOption("log") == str(tmp_path / "ours.log")
        assert conn.simulation.getOption("remote-port") != str(taken)
        conn.simulationStep()
        assert conn.simulation.getTime() == 1.0
    finally:
        session._close_traci(conn)
        if blocker is not None:
            blocker.close()
        if stranger is not None:
            stranger.wait(timeout=30)
    if stranger is not None:  # it took our dropped connection as its client, and ended when it went
        assert "connection" in (tmp_path / "stranger.log").read_text().lower() or stranger.returncode != 0
