"""The Supervisor reads the learner through one narrow interface (learner.ForSupervisor): a fake
with only those methods is enough to drive its restart, give-up and failure decisions, with fake
processes in place of spawned ones."""
from __future__ import annotations

import time
from types import SimpleNamespace

from dist_tlc.config import load_config
from dist_tlc.events import evaluator_id, read_events
from dist_tlc.rundir import RunDir
from dist_tlc.wiring import Supervisor

E0 = evaluator_id(0)


class FakeLearner:
    """Only what ForSupervisor offers."""

    def __init__(self, evaluators: int = 1):
        self.evaluator_ids = [evaluator_id(i) for i in range(evaluators)]
        self.heard: dict[int, float] = {}
        self.worked: dict[int, float] = {}
        self.started_calls: list[tuple[int, int]] = []
        self.lost: list[tuple[int, bool]] = []
        self.steps = 0

    def first_episode(self, actor_id: int) -> int:
        return 0

    def started(self, actor_id: int, incarnation: int) -> None:
        self.started_calls.append((actor_id, incarnation))

    def last_heard(self, actor_id: int, since: float) -> float:
        return max(self.heard.get(actor_id, since), since)

    def worked_since(self, actor_id: int, since: float) -> bool:
        return self.worked.get(actor_id, 0.0) >= since

    def evaluator_lost(self, eid: int, down: bool = False) -> None:
        self.lost.append((eid, down))

    def decided(self) -> bool:
        return self.steps > 0

    def time_s(self) -> float:
        return 1.5


class FakeProc:
    def __init__(self, alive: bool, exitcode: int | None = None):
        self.alive, self.exitcode, self.killed = alive, exitcode, False

    def is_alive(self) -> bool:
        return self.alive

    def kill(self) -> None:
        self.alive, self.killed = False, True

    def join(self, timeout: float | None = None) -> None:
        pass


def _supervisor(tmp_path, learner: FakeLearner, **transport):
    cfg = load_config(None, {f"transport.{k}": v for k, v in transport.items()})
    rd = RunDir(tmp_path / "r")
    sup = Supervisor(cfg, learner, SimpleNamespace(data_address="tcp://x:1", param_address="tcp://x:2"), 1, "",
                     rd, "run-x")
    restarted: list[int] = []

    def start(actor_id: int) -> None:  # what Supervisor.start records, without a process
        restarted.append(actor_id)
        sup.procs[actor_id] = FakeProc(alive=True)
        sup.started_at[actor_id] = time.monotonic()

    sup.start = start  # type: ignore[method-assign]
    return sup, rd, restarted


def test_a_dead_actor_is_restarted_and_a_lost_evaluator_s_epoch_handed_on(tmp_path):
    learner = FakeLearner()
    sup, rd, restarted = _supervisor(tmp_path, learner)
    now = time.monotonic()
    sup.procs = {0: FakeProc(alive=False, exitcode=1), E0: FakeProc(alive=False, exitcode=-9)}
    sup.started_at = {0: now - 5.0, E0: now - 5.0}
    learner.worked[0] = now - 1.0  # it had worked since it started: a crash, not a broken start
    learner.steps = 10
    sup._last_check = now - 2.0
    sup.check()
    assert restarted == [0, E0] and learner.lost == [(E0, False)]
    events = read_events(rd.path, ["restart"])
    assert [(e["actor_id"], e["why"], e["time_s"]) for e in events] == [(0, "exited with code 1", 1.5),
                                                                        (E0, "exited with code -9", 1.5)]
    assert sup.failure is None


def test_a_silent_actor_is_killed_and_an_actor_that_never_works_ends_the_run(tmp_path):
    learner = FakeLearner()
    sup, rd, restarted = _supervisor(tmp_path, learner, actor_timeout_seconds=10.0)
    now = time.monotonic()
    hung = FakeProc(alive=True)
    sup.procs, sup.started_at = {0: hung}, {0: now - 30.0}
    learner.heard[0] = now - 20.0  # heard once, silent for 20 s since
    sup._last_check = now - 2.0
    sup.check()
    assert hung.killed and restarted == [0]
    assert read_events(rd.path, ["restart"])[0]["why"] == "silent for 10 s"
    for _ in range(Supervisor.FAILED_STARTS):  # it dies before any work, start after start
        sup.procs[0] = FakeProc(alive=False, exitcode=2)
        sup._last_check = 0.0
        sup.check()
    assert sup.failure is not None and "before its first decision" in sup.failure
    assert read_events(rd.path, ["gave_up"])[-1]["actor_id"] == 0


def test_no_decision_within_the_startup_timeout_is_a_failure(tmp_path):
    learner = FakeLearner()
    sup, _, _ = _supervisor(tmp_path, learner, startup_timeout_seconds=5.0)
    sup._t0, sup._last_check = time.monotonic() - 6.0, 0.0
    sup.check()
    assert sup.failure is not None and "no decision from any actor in the first 5 s" in sup.failure
    learner.steps = 1
    sup.failure, sup._last_check = None, 0.0
    sup.check()
    assert sup.failure is None


class StoppingProc(FakeProc):
    """A live process that records, in `log`, each terminate and join; `exits_on_join`: it has seen
    the stop broadcast and exits within the grace."""

    def __init__(self, name: str, log: list[tuple[str, str]], exits_on_join: bool):
        super().__init__(alive=True)
        self.name, self.log, self.exits_on_join, self.terminated = name, log, exits_on_join, False

    def terminate(self) -> None:
        self.log.append(("terminate", self.name))
        self.alive, self.terminated = False, True

    def join(self, timeout: float | None = None) -> None:
        self.log.append(("join", self.name))
        if self.exits_on_join:
            self.alive = False


def test_stop_terminates_a_process_never_heard_from_at_once_and_gives_the_others_their_grace(tmp_path):
    learner = FakeLearner()
    sup, _, _ = _supervisor(tmp_path, learner)
    now = time.monotonic()
    log: list[tuple[str, str]] = []
    working = StoppingProc("working", log, exits_on_join=True)  # heard: it sees the broadcast and exits
    hung = StoppingProc("hung", log, exits_on_join=False)  # heard, but still there after the grace
    starting = StoppingProc("starting", log, exits_on_join=False)  # started, never heard (still importing)
    sup.procs = {0: working, 1: hung, 2: starting}
    sup.started_at = {0: now - 5.0, 1: now - 5.0, 2: now - 1.0}
    learner.heard = {0: now - 0.5, 1: now - 0.5, 2: now - 3.0}  # 2's last word came from its predecessor
    sup.stop(grace_s=0.5)  # all of it waited on "hung" (a fake's join returns at once: 10 s took 10 s)
    assert log[0] == ("terminate", "starting")  # before waiting on anyone
    assert not working.terminated and hung.terminated and starting.terminated
    assert log.index(("join", "hung")) < log.index(("terminate", "hung"))  # the grace first


class DeafProc(StoppingProc):
    """Heard from, but it lost the stop broadcast: it exits once it has been told `tells_needed` times."""

    def __init__(self, log: list[tuple[str, str]], told: list[int], tells_needed: int):
        super().__init__("deaf", log, exits_on_join=False)
        self.told, self.tells_needed = told, tells_needed

    def join(self, timeout: float | None = None) -> None:
        self.log.append(("join", self.name))
        if len(self.told) >= self.tells_needed:
            self.alive = False


def test_stop_repeats_the_stop_broadcast_while_it_waits(tmp_path):
    """A busy process's full socket queue drops a broadcast: the stop goes out again every
    STOP_REPEAT_SECONDS of the grace, so one that lost the first ones exits when it hears a later
    one instead of being terminated at the end of the grace."""
    learner = FakeLearner()
    sup, _, _ = _supervisor(tmp_path, learner)
    now = time.monotonic()
    log: list[tuple[str, str]] = []
    told: list[int] = []
    deaf = DeafProc(log, told, tells_needed=3)
    sup.procs, sup.started_at, learner.heard = {0: deaf}, {0: now - 5.0}, {0: now - 0.5}
    t0 = time.monotonic()
    sup.stop(grace_s=10.0, tell=lambda: told.append(1))
    assert len(told) == 3 and not deaf.alive and not deaf.terminated  # it exited on its own, on the third
    assert time.monotonic() - t0 < 5.0


class FakeEndpoint:
    """param_peers() as the learner's PUB monitor counts them: remote hosts leave one by one."""

    def __init__(self, peers: list[int]):
        self.peers = peers

    def param_peers(self) -> int:
        return self.peers.pop(0) if len(self.peers) > 1 else self.peers[0]


def test_remote_hosts_are_told_to_stop_until_they_have_left(monkeypatch):
    from dist_tlc import wiring
    monkeypatch.setattr(wiring, "STOP_REPEAT_SECONDS", 0.01)
    told: list[int] = []
    wiring._see_remote_actors_off(FakeEndpoint([2, 2, 1, 0]), lambda: told.append(1), seconds=10.0)
    assert len(told) == 3  # until the last remote peer has gone, not the 10 s
    told.clear()
    wiring._see_remote_actors_off(FakeEndpoint([0]), lambda: told.append(1), seconds=10.0)
    assert told == []  # none connected: a local run loses no time
    t0 = time.monotonic()
    wiring._see_remote_actors_off(FakeEndpoint([1]), lambda: told.append(1), seconds=0.2)
    assert told and 0.2 <= time.monotonic() - t0 < 2.0  # one that never leaves: only until the deadline
