"""One parameter stream per host: actors started with --connect share a ParamForwarder (XSUB/XPUB)."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import free_port

from dist_tlc.events import read_events
from dist_tlc.rundir import RunDir, load_checkpoint
from dist_tlc.transport import ActorEndpoint, LearnerEndpoint, Message, ParamForwarder

ROOT = Path(__file__).resolve().parent.parent
SMOKE = ROOT / "configs" / "smoke.toml"


def _params(run_id: str, version: int) -> Message:
    return Message("params", run_id, -1, version, meta={}, arrays={"w": np.full(4, version, np.float32)})


def _wait_for(predicate, seconds: float = 10.0) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_forwarder_fans_out_one_upstream_subscription_and_keeps_channels():
    """Three actors behind one forwarder: the learner sees one peer, every actor gets every
    channel it subscribed to (and not the other), and the learner still sees one peer after
    a fourth actor joins the same forwarder."""
    with LearnerEndpoint("run") as learner, ParamForwarder(learner.param_address) as fwd:
        actors = [ActorEndpoint("run", learner.data_address, fwd.address, plain_params=True) for _ in range(3)]
        evaluator = ActorEndpoint("run", learner.data_address, fwd.address, plain_params=True, channel="evaluator")
        try:
            assert _wait_for(lambda: learner.param_peers() == 1), learner.param_peers()
            got: dict[int, int] = {}

            def everyone_has(version: int) -> bool:  # PUB/SUB joins late: publish until all hear it
                learner.publish(_params("run", version))
                for i, a in enumerate(actors):
                    msg = a.poll_params(20)
                    if msg is not None:
                        got[i] = msg.param_version
                return all(got.get(i) == version for i in range(len(actors)))

            assert _wait_for(lambda: everyone_has(7)), got
            assert evaluator.poll_params(200) is None  # the actors' channel never reaches the evaluator's
            learner.publish(_params("run", 9), channel="evaluator")
            msg = evaluator.poll_params(2000)
            assert msg is not None and msg.param_version == 9
            assert float(msg.arrays["w"][0]) == 9.0
            actors.append(ActorEndpoint("run", learner.data_address, fwd.address, plain_params=True))
            time.sleep(0.3)
            assert learner.param_peers() == 1
        finally:
            for a in (*actors, evaluator):
                a.close()


def test_learner_counts_direct_param_peers():
    with LearnerEndpoint("run") as learner:
        actors = [ActorEndpoint("run", learner.data_address, learner.param_address) for _ in range(3)]
        try:
            assert _wait_for(lambda: learner.param_peers() == 3), learner.param_peers()
            actors.pop().close()
            assert _wait_for(lambda: learner.param_peers() == 2), learner.param_peers()
        finally:
            for a in actors:
                a.close()


@pytest.mark.slow
def test_two_actor_groups_on_two_hosts_each_one_stream(tmp_path):
    """Two "hosts" on loopback, `--connect` groups of 2 actors and of 1, each with its own forwarder,
    plus one local actor: every group's gradients are applied (a lone remote actor's too), and the
    learner's parameter broadcast has 3 peers (the local actor and one per group), not 4."""
    data_port, param_port = free_port(), free_port()
    ports = ["--set", f"transport.data_port={data_port}", "--set", f"transport.param_port={param_port}"]
    common = ["--config", str(SMOKE), "--set", "a3c.rollout_steps=8", "--set", "train.eval_every_episodes=0",
              "--set", 'train.tensorboard="false"']
    train = [sys.executable, str(ROOT / "launch" / "train.py")]
    run = tmp_path / "learner"
    # 2400 decisions (was 4000): the learner's own actor starts last (it is spawned once the learner
    # is up), and its share is what a short budget could starve: it applied 68 updates in a
    # 4000-step run, 13 in a 2000-step one and 2 in a 1200-step one
    learner = subprocess.Popen([*train, *common, *ports, "--workers", "1", "--max-steps", "2400",
                                "--run-dir", str(run)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    groups = [subprocess.Popen([*train, *common, *ports, "--workers", str(n), "--connect", f"tcp://127.0.0.1:{data_port}",
                                "--actor-id-offset", str(first)], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
              for first, n in ((1, 2), (3, 1))]
    try:
        _, err = learner.communicate(timeout=300)
        assert learner.returncode == 0, err[-3000:]
        for g in groups:  # they exit on the learner's stop broadcast, which came through their forwarder
            _, gerr = g.communicate(timeout=60)
            assert g.returncode == 0, gerr[-3000:]
            assert "share one parameter stream" in gerr
    finally:
        for p in (learner, *groups):
            if p.poll() is None:
                p.kill()
    c = load_checkpoint(RunDir(run).checkpoints()[-1])["counters"]["contributions"]
    assert c.get("0", 0) > 0, c
    assert c.get("1", 0) + c.get("2", 0) > 0, c  # host A's actors' gradients were applied
    assert c.get("3", 0) > 0, c  # and host B's one actor's
    peers = [e["n"] for e in read_events(run, ["param_peers"])]
    assert peers and max(peers) == 3, peers


def _fake_ssh_bin(tmp_path: Path) -> tuple[Path, Path]:
    """`ssh HOST CMD` and `scp ...` that only record what they were asked to do."""
    bin_dir, log = tmp_path / "bin", tmp_path / "calls.log"
    bin_dir.mkdir()
    for name in ("ssh", "scp"):
        script = bin_dir / name
        script.write_text(f'#!/usr/bin/env bash\nprintf "%s\\0" {name} "$@" >> {log}\nprintf "\\n" >> {log}\n')
        script.chmod(0o755)
    return bin_dir, log


def test_ssh_launcher_gives_each_host_its_ids_keys_and_the_total(tmp_path):
    from dist_tlc.transport import generate_keys

    bin_dir, log = _fake_ssh_bin(tmp_path)
    generate_keys(tmp_path / "keys")
    env = {"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path)}
    out = subprocess.run(["bash", str(ROOT / "launch" / "ssh_actors.sh"), "--learner", "tcp://10.0.0.1:5555",
                          "--config", "a3c_tuned", "--workers", "3", "--keys", str(tmp_path / "keys"),
                          "--hosts", "nodeA nodeB", "--first-id", "2", "--", "--set", "train.seed=7"],
                         env=env, capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    calls = [line.split("\0")[:-1] for line in log.read_text().splitlines() if line]
    starts = [c for c in calls if c[0] == "ssh" and "nohup" in c[-1]]
    assert [c[1] for c in starts] == ["nodeA", "nodeB"]
    for (_, host, remote), first in zip(starts, (2, 5)):
        assert f"--actor-id-offset {first} " in remote and "--total-actors 8 " in remote, remote
        assert "--connect tcp://10.0.0.1:5555" in remote and "--workers 3 " in remote
        assert "train.seed=7" in remote and "transport.keys_dir" in remote and "$HOME/.dist_tlc_keys" in remote
        assert subprocess.run(["bash", "-n", "-c", remote]).returncode == 0  # the remote shell can parse it
    copies = [c for c in calls if c[0] == "scp"]
    assert len(copies) == 2 and all(not any(a.endswith("server.key_secret") for a in c) for c in copies)
    assert "ids 2..7" in out.stdout


def test_ssh_launcher_refuses_a_key_folder_without_client_keys(tmp_path):
    bin_dir, log = _fake_ssh_bin(tmp_path)
    (tmp_path / "keys").mkdir()
    out = subprocess.run(["bash", str(ROOT / "launch" / "ssh_actors.sh"), "--learner", "tcp://h:5555", "--config",
                          "a3c_tuned", "--workers", "1", "--keys", str(tmp_path / "keys"), "--hosts", "n"],
                         env={"PATH": f"{bin_dir}:/usr/bin:/bin"}, capture_output=True, text=True, timeout=30)
    assert out.returncode == 2 and "no server.key there" in out.stderr
    assert not log.exists()  # nothing was started


def test_remote_actor_group_checks_its_ids():
    from dist_tlc.config import load_config
    from dist_tlc.wiring import run_remote_actors

    cfg = load_config(SMOKE)
    with pytest.raises(ValueError, match="--total-actors 3 is less than"):
        run_remote_actors(cfg, "tcp://127.0.0.1:5555", 2, first_id=2, total_actors=3)
    with pytest.raises(ValueError, match="expected tcp://HOST:PORT"):
        run_remote_actors(cfg, "127.0.0.1:5555", 2)
