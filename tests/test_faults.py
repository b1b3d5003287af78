"""Faults the launcher must survive, and those it must report (real processes).

Survive: an actor killed mid-run is restarted under the same id, a simulation error ends the
episode, not the actor. Report (issue 16): a run that cannot start is never reported as done.
With files SUMO refuses at load (here a vehicle of an unknown type, which the loader's checks do
not look for), `evaluate` and `train --debug` give one `error:` line and exit 2, and a
distributed run ends with exit status 1 and the actor's error on its final line instead of
restarting dead actors until its budget runs out and saying `done: 0 steps`."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import free_port, proc_parent_and_group

from dist_tlc.rundir import RunDir, load_checkpoint

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"
NET = ROOT / "configs" / "nets" / "four_phase" / "four_phase.net.xml"
pytestmark = [pytest.mark.sumo, pytest.mark.slow]


def _actor_processes(pid: int) -> list[int]:
    """The actor and evaluator processes of the launcher `pid`: its descendants by name (forked from
    the launcher's fork server, or spawned by the launcher itself)."""
    from dist_tlc.events import ACTOR_PROCESS_PREFIX, EVALUATOR_PROCESS_PREFIX
    from dist_tlc.tools.soak import descendants, process_table
    return [p.pid for p in descendants(process_table(), pid)
            if p.state != "Z" and p.name.startswith((ACTOR_PROCESS_PREFIX, EVALUATOR_PROCESS_PREFIX))]


def _group_of(entry: Path) -> int | None:
    stat = proc_parent_and_group(entry)
    return None if stat is None else stat[1]


def test_sigkill_of_an_actor_mid_run_is_restarted(tmp_path):
    run = tmp_path / "run"
    # 800 decisions (was 1500): the kill comes at the first checkpoint (20 updates, ~160 decisions) and
    # the supervisor logs the restart within a second of it; what is left is margin for a late kill
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(SMOKE),
                             "--workers", "2", "--max-steps", "800", "--run-dir", str(run),
                             "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0",
                             "--set", "train.checkpoint_every=20"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not RunDir(run).checkpoints():
            time.sleep(0.5)  # wait until training is under way
        assert RunDir(run).checkpoints(), "no checkpoint before the kill"
        for _ in range(40):  # the newest one; a checkpoint listed may be rotated away before it is read
            try:
                updates_before = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["updates"]
                break
            except FileNotFoundError:
                time.sleep(0.05)
        victims = _actor_processes(proc.pid)
        assert len(victims) == 2, victims
        os.kill(victims[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-3000:]
    log = (run / "log.txt").read_text()
    assert "restarting it under the same id" in log
    c = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
    assert c["steps"] >= 800 and c["updates"] > updates_before
    assert set(c["contributions"]) == {"0", "1"}


def test_a_simulation_error_ends_the_episode_not_the_actor(tmp_path, monkeypatch):
    import libsumo

    from dist_tlc.config import load_config
    from dist_tlc.env import make_signal_env
    cfg = load_config(SMOKE)
    with make_signal_env(cfg) as env:
        env.reset(seed=3)
        real_step = libsumo.simulationStep
        calls = {"n": 0}

        def failing_step(*a):
            calls["n"] += 1
            if calls["n"] == 7:
                raise libsumo.TraCIException("injected teleport storm")
            return real_step(*a)

        monkeypatch.setattr(libsumo, "simulationStep", failing_step)
        infos = []
        for _ in range(3):
            _, _, term, trunc, info = env.step(0)
            infos.append(info)
            if trunc:
                break
        assert trunc and "injected" in infos[-1]["sim_error"] and "episode_metrics" in infos[-1]
        monkeypatch.setattr(libsumo, "simulationStep", real_step)
        obs, info = env.reset(seed=4)  # the same env goes on with a new episode
        _, _, _, trunc, _ = env.step(1)
        assert not trunc


def test_a_truncated_checkpoint_falls_back_to_the_previous_one(tmp_path):
    import torch
    rd = RunDir(tmp_path / "run")
    for updates in (10, 20):
        rd.save_checkpoint({"model": {"w": torch.ones(3) * updates}, "counters": {"updates": updates}}, updates)
    newest = rd.checkpoints()[-1]
    newest.write_bytes(newest.read_bytes()[:50])  # a crash mid-write on a filesystem without atomic rename
    state, path = rd.load_latest_checkpoint()
    assert state["counters"]["updates"] == 10 and path.name.endswith("000000010.pt")
    assert "unreadable" in (tmp_path / "run" / "log.txt").read_text()


def test_a_port_in_use_is_one_clear_error(tmp_path):
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = subprocess.run([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(SMOKE),
                               "--workers", "1", "--max-steps", "10", "--run-dir", str(tmp_path / "r"),
                               "--set", f"transport.data_port={port}"],
                              capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2
    assert "error:" in proc.stderr and str(port) in proc.stderr and "Traceback" not in proc.stderr


# the in-process fault tests run on the one-signal smoke junction and on every signal of the 2x2 grid
SCENARIOS = {"junction": (SMOKE, {}),
             "grid2x2": ("grid2x2_baselines", {"env.observation": "camera", "scenario.episode_seconds": 100})}


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_learner_drops_bad_messages_and_keeps_training(tmp_path, scenario):
    import numpy as np

    from dist_tlc.config import load_config
    from dist_tlc.transport import InProcHub, Message, encode
    from dist_tlc.wiring import make_actor, make_learner
    path, extra = SCENARIOS[scenario]
    cfg = load_config(path, {"train.algo": "a3c", "a3c.rollout_steps": 8, "train.eval_every_episodes": 0,
                             "train.log_every_seconds": 600.0, "train.tensorboard": False, **extra})
    hub = InProcHub("run-x")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "r"), "run-x", echo=False)
    actor = make_actor(cfg, 0, hub.actor_side(0), "run-x", n_actors=1)
    try:
        learner.publish(force=True)
        actor.step()
        learner.step(timeout_ms=0)
        assert learner.core.updates == 1
        grads = {k: np.zeros_like(v.detach().numpy()) for k, v in learner.core.model.named_parameters()}
        nan = {k: v.copy() for k, v in grads.items()}
        next(iter(nan.values())).flat[0] = np.nan
        me = learner.incarnation  # a valid learner token, so each message fails only its own check

        def meta(seq: int, token: str) -> dict:
            return {"seq": seq, "incarnation": 5, "steps": 8, "learner": token}
        bad = [
            [b"garbage"],
            encode(Message("gradients", "run-x", 0, 1, meta=meta(99, me), arrays=grads))[:2],  # truncated
            encode(Message("gradients", "other-run", 0, 1, meta=meta(100, me), arrays=grads)),
            encode(Message("gradients", "run-x", 0, 1, meta=meta(101, me), arrays=nan)),
            encode(Message("gradients", "run-x", 0, 1, meta=meta(102, me),
                           arrays={k: np.zeros((2, 2), np.float32) for k in grads})),  # wrong shapes
            encode(Message("gradients", "run-x", 0, 1, meta=meta(103, "a-dead-one"),
                           arrays=grads)),  # computed against another learner incarnation's parameters
        ]
        for frames in bad:
            hub.inject([bytes(f) for f in frames])
        learner.step(timeout_ms=0)
        assert learner.core.updates == 1  # none of them was applied
        assert sum(hub.learner_side().dropped.values()) == 4  # garbage, truncated, another run's, NaN
        assert sum(learner.dropped.values()) == len(bad)  # the transport's drops are the learner's too (metrics, done)
        assert learner.dropped["other_learner"] == 1
        actor.step()
        learner.step(timeout_ms=0)
        assert learner.core.updates == 2  # and training goes on
    finally:
        actor.runner.env.close()


def test_ctrl_c_writes_a_final_checkpoint(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch" / "train.py"), "--config", str(SMOKE),
                             "--workers", "1", "--run-dir", str(run), "--set", "a3c.rollout_steps=8",
                             "--set", "train.eval_every_episodes=0", "--set", "train.checkpoint_every=1000000",
                             "--set", "train.log_every_seconds=0.5"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            # a terminal's Ctrl-C: restore SIGINT, which a shell ignores in background
                            # jobs (`.ci/run &`) and children inherit; Python then never raises KeyboardInterrupt
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # wait until it has learned something
            rows = RunDir(run, create=False).read_rows("metrics") if run.exists() else []
            if rows and int(rows[-1]["train/updates"]) > 0:
                break
            time.sleep(0.5)
        assert not RunDir(run, create=False).checkpoints()  # none yet: checkpoint_every is huge
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # say who is still there, for whoever debugs a hang
            alive = [(e.name, (e / "comm").read_text().strip()) for e in Path("/proc").iterdir()
                     if e.name.isdigit() and _group_of(e) == proc.pid]
            log = (run / "log.txt").read_text()[-1500:] if (run / "log.txt").exists() else ""
            pytest.fail(f"still running 60 s after SIGINT: {alive}; learner exit code {proc.poll()}; log tail:\n{log}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted: writing a final checkpoint" in (run / "log.txt").read_text()
    assert load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["updates"] > 0


@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_an_actor_rejoins_a_restarted_learner(tmp_path, algo, scenario):
    """The learner dies and comes back from its checkpoint (--resume) on the same address: the
    actor keeps running, its in-flight work against the dead learner is not applied, and it goes
    on contributing to the new one (Ape-X: re-sending the frames the new learner never saw)."""
    from dist_tlc.config import load_config
    from dist_tlc.transport import InProcHub
    from dist_tlc.wiring import make_actor, make_learner
    path, extra = SCENARIOS[scenario]
    cfg = load_config(path, {"train.algo": algo, "a3c.rollout_steps": 8, "train.eval_every_episodes": 0,
                             "train.log_every_seconds": 600.0, "apex.send_every": 8, "apex.min_replay": 50000,
                             "train.tensorboard": False, **extra})
    hub = InProcHub("run-x")
    rd = RunDir(tmp_path / "r")
    first = make_learner(cfg, hub.learner_side(), rd, "run-x", echo=False)
    actor = make_actor(cfg, 0, hub.actor_side(0), "run-x", n_actors=1)
    try:
        first.publish(force=True)
        for _ in range(2):
            actor.step()
            first.step(timeout_ms=0)
        first.checkpoint()
        applied = first.contributions[0]
        assert applied == 2
        actor.step()
        first.step(timeout_ms=0)  # applied after the checkpoint: lost with the first learner
        if algo == "a3c":
            actor.step()  # computed against the first learner, still in flight when it dies
        second = make_learner(cfg, hub.learner_side(), rd, "run-x", resume=rd.load_latest_checkpoint()[0],
                              echo=False)
        assert second.incarnation != first.incarnation
        second.publish(force=True)
        second.step(timeout_ms=0)
        if algo == "a3c":
            assert second.dropped["other_learner"] == 1  # never applied against the new parameters
            assert second.core.updates == applied
        for _ in range(2):
            actor.step()
            second.step(timeout_ms=0)
        assert actor.rejoins == 1 and actor.learner_token == second.incarnation
        assert second.contributions[0] == applied + 2  # the checkpoint's count, then the new work
        if algo == "apex":
            # the new learner's replay is empty (no saved replay) and the frames of the current stack went
            # to the dead learner; re-sent, every transition after the rejoin resolves its frames
            n_agents = actor.runner.env.n_agents if hasattr(actor.runner.env, "n_agents") else 1
            assert second.core.replay.skipped == 0 and len(second.core.replay) == 16 * n_agents
    finally:
        actor.runner.env.close()


def test_an_actor_pauses_while_no_learner_publishes(tmp_path):
    from dist_tlc.config import load_config
    from dist_tlc.transport import InProcHub
    from dist_tlc.wiring import make_actor, make_learner
    cfg = load_config(SMOKE, {"a3c.rollout_steps": 8, "train.eval_every_episodes": 0,
                              "transport.pause_after_seconds": 0.5, "transport.learner_timeout_seconds": 2.5})
    hub = InProcHub("run-x")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "r"), "run-x", echo=False)
    actor = make_actor(cfg, 0, hub.actor_side(0), "run-x", n_actors=1)
    try:
        learner.publish(force=True)
        assert actor.step() == 8
        learner.publish(force=True)
        actor.sync_params()  # silence counts from the newest parameters
        time.sleep(0.6)  # the learner goes quiet
        actor.step()
        assert actor.paused and not actor.stopped
        assert actor.step() == 0  # paused: no decisions, nothing queued for a learner that is away
        learner.publish(force=True)
        assert actor.step() == 8 and not actor.paused  # it is back: act on
        time.sleep(2.6)
        actor.step()
        actor.step()
        assert actor.stopped  # past learner_timeout_seconds: give up
    finally:
        actor.runner.env.close()


def test_a_send_queue_that_stays_full_pauses_the_actor_instead_of_killing_it(tmp_path):
    """A learner killed mid-run leaves the actor's send queue full: the blocked send's timeout must
    not end the actor (it did, when a --resume took longer than the timeout); the message is
    dropped, the actor pauses, and the next parameters set it acting again."""
    from dist_tlc.config import load_config
    from dist_tlc.transport import InProcHub, TransportTimeout
    from dist_tlc.wiring import make_actor, make_learner
    cfg = load_config(SMOKE, {"a3c.rollout_steps": 8, "train.eval_every_episodes": 0})
    hub = InProcHub("run-x")
    learner = make_learner(cfg, hub.learner_side(), RunDir(tmp_path / "r"), "run-x", echo=False)
    actor = make_actor(cfg, 0, hub.actor_side(0), "run-x", n_actors=1)
    real_send = actor.transport.send

    def full_queue(msg):
        raise TransportTimeout(f"actor 0: could not queue {msg.kind!r} within 10000 ms")
    try:
        learner.publish(force=True)
        assert actor.step() == 8
        actor.transport.send = full_queue
        assert actor.step() == 8  # its rollout could not be queued: dropped, not raised
        assert actor.paused and not actor.stopped and actor.send_timeouts >= 1
        assert actor.step() == 0  # paused: nothing more is computed for a learner that is away
        actor.transport.send = real_send
        learner.publish(force=True)
        assert actor.step() == 8 and not actor.paused
    finally:
        actor.runner.env.close()


def test_a_remote_actor_survives_a_learner_restart(tmp_path):
    """SIGKILL the learner, --resume it on the same ports: the remote (--connect) actor process
    pauses, rejoins the new learner on its own, and its gradients are applied again."""
    data_port, param_port = free_port(), free_port()
    ports = ["--set", f"transport.data_port={data_port}", "--set", f"transport.param_port={param_port}"]
    common = ["--config", str(SMOKE), "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0",
              "--set", "train.checkpoint_every=10"]
    run = tmp_path / "learner"
    train = [sys.executable, str(ROOT / "launch" / "train.py")]
    learner = subprocess.Popen([*train, *common, *ports, "--workers", "1", "--max-steps", "1000000",
                                "--run-dir", str(run)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    remote = subprocess.Popen([*train, *common, *ports, "--workers", "1", "--connect", f"tcp://127.0.0.1:{data_port}",
                               "--actor-id-offset", "1"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    resumed = None
    try:
        deadline = time.monotonic() + 150
        saved = None
        while time.monotonic() < deadline:  # until a checkpoint holds work from the remote actor
            ckpts = RunDir(run, create=False).checkpoints() if run.exists() else []
            saved = load_checkpoint(ckpts[-1])["counters"] if ckpts else None
            if saved and saved["contributions"].get("1", 0) > 0:
                break
            time.sleep(0.5)
        assert saved and saved["contributions"].get("1", 0) > 0, saved
        os.kill(learner.pid, signal.SIGKILL)
        learner.wait(10)
        time.sleep(1.0)
        assert remote.poll() is None  # the remote actor waits for a learner to come back
        saved = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
        resumed = subprocess.run([*train, "--resume", str(run), "--max-steps", str(saved["steps"] + 400)], cwd=ROOT,
                                 capture_output=True, text=True, timeout=240)
        assert resumed.returncode == 0, resumed.stderr[-3000:]
        _, err = remote.communicate(timeout=60)  # the same process, stopped by the new learner's broadcast
        assert remote.returncode == 0, err[-3000:]
    finally:
        for p in (learner, remote):
            if p.poll() is None:
                p.kill()
    assert "rejoining" in err
    final = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]
    assert final["contributions"]["1"] > saved["contributions"]["1"], (saved, final)
    assert final["steps"] >= saved["steps"] + 400


def test_a_checkpoint_restores_every_random_stream(tmp_path):
    import random

    import numpy as np
    import torch

    from dist_tlc.config import load_config
    from dist_tlc.transport import InProcHub
    from dist_tlc.wiring import make_learner
    cfg = load_config(SMOKE, {"train.algo": "apex", "train.eval_every_episodes": 0})
    rd = RunDir(tmp_path / "r")
    learner = make_learner(cfg, InProcHub("run-x").learner_side(), rd, "run-x", echo=False)
    random.seed(1), np.random.seed(2), torch.manual_seed(3)
    learner.core.replay._rng = np.random.default_rng(4)
    learner.checkpoint()

    def draws(replay) -> tuple:
        return random.random(), float(np.random.rand()), float(torch.rand(())), float(replay._rng.random())

    expected = draws(learner.core.replay)
    random.seed(9), np.random.seed(9), torch.manual_seed(9)  # what a fresh process would have
    resumed = make_learner(cfg, InProcHub("run-x").learner_side(), rd, "run-x",
                           resume=rd.load_latest_checkpoint()[0], echo=False)
    assert draws(resumed.core.replay) == expected


def test_the_learner_counts_messages_missing_from_an_actors_sequence(tmp_path):
    from dist_tlc.config import load_config
    from dist_tlc.transport import InProcHub, Message
    from dist_tlc.wiring import make_learner
    cfg = load_config(SMOKE, {"train.eval_every_episodes": 0})
    rd = RunDir(tmp_path / "r")
    learner = make_learner(cfg, InProcHub("run-x").learner_side(), rd, "run-x", echo=False)

    def beat(incarnation: int, seq: int) -> Message:
        return Message("heartbeat", "run-x", 0, 0, meta={"incarnation": incarnation, "seq": seq})

    for inc, seq in [(7, 1), (7, 2), (7, 5), (7, 5), (8, 1), (8, 2)]:  # 3 and 4 lost; 5 repeated; a restart
        learner.handle(beat(inc, seq))
    assert learner.seq_gaps == 2 and learner.dropped["duplicate"] == 1
    learner.checkpoint()
    resumed = make_learner(cfg, InProcHub("run-x").learner_side(), rd, "run-x",
                           resume=rd.load_latest_checkpoint()[0], echo=False)
    assert resumed.seq_gaps == 2


# ------------------------------------------------------------------ a run that cannot start (issue 16)
def bad_scenario(tmp_path: Path) -> Path:
    shutil.copy(NET, tmp_path / "j.net.xml")
    (tmp_path / "j.rou.xml").write_text(
        '<routes>\n  <vType id="car" length="5"/>\n'
        '  <vehicle id="v0" type="nosuch" depart="0"><route edges="N2C C2S"/></vehicle>\n'
        '  <vehicle id="v1" type="car" depart="1"><route edges="W2C C2E"/></vehicle>\n</routes>\n')
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[scenario]\nkind = "files"\nnet_file = "j.net.xml"\nroute_file = "j.rou.xml"\n'
                   'episode_seconds = 100\n[env]\nobservation = "vector"\n[train]\neval_every_episodes = 0\n')
    return cfg


def run_script(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def test_sumo_refusing_the_files_is_one_line_in_evaluate_and_debug(tmp_path):
    cfg = bad_scenario(tmp_path)
    for args in (["launch/evaluate.py", "--config", str(cfg), "--controller", "max-pressure", "--episodes", "1"],
                 ["launch/train.py", "--config", str(cfg), "--debug", "--max-steps", "10",
                  "--run-dir", str(tmp_path / "dbg")]):
        proc = run_script(*args)
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
        last = proc.stderr.strip().splitlines()[-1]
        assert last.startswith("error: SUMO could not load") and "j.rou.xml" in last and "'nosuch'" in last, last


def test_a_distributed_run_whose_actors_cannot_start_fails_with_their_error(tmp_path):
    cfg = bad_scenario(tmp_path)
    t0 = time.monotonic()
    proc = run_script("launch/train.py", "--config", str(cfg), "--workers", "2", "--max-minutes", "2",
               "--run-dir", str(tmp_path / "run"))
    took = time.monotonic() - t0
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-3000:])
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("error: actor") and "before its first decision" in last and "'nosuch'" in last, last
    assert took < 90, f"it should stop after {3} failed starts, not run out its 2-minute budget ({took:.0f} s)"
    from dist_tlc.events import read_events
    failed = read_events(tmp_path / "run", ["failed"])
    assert len(failed) == 1 and "'nosuch'" in failed[0]["why"]
    restarts = read_events(tmp_path / "run", ["restart"])
    assert restarts and all("'nosuch'" in e["last_error"] for e in restarts)
    assert read_events(tmp_path / "run", ["done"])[0]["steps"] == 0


def test_no_decision_within_the_startup_timeout_fails_the_run(tmp_path):
    proc = run_script("launch/train.py", "--config", "configs/smoke.toml", "--workers", "1", "--max-minutes", "2",
               "--set", "transport.startup_timeout_seconds=1.0", "--run-dir", str(tmp_path / "run"))
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "no decision from any actor in the first 1 s" in proc.stderr.strip().splitlines()[-1]
