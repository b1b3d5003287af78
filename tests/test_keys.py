"""CURVE keys (issue 22): secrets are 0600 from their first byte; one keypair per actor host, and
removing a host's public key revokes it."""
from __future__ import annotations

import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_transport import RUN, grad_msg  # a message the transport accepts, whatever its checks are

from dist_tlc.transport import ActorEndpoint, ClientKeys, LearnerEndpoint, ServerKeys, generate_keys
from dist_tlc.transport.security import AUTHORIZED_DIR, CLIENTS_DIR, generate_client_keys

ROOT = Path(__file__).resolve().parent.parent


def _no_chmod(monkeypatch):
    """A secret that is only chmodded after it was written was readable by others meanwhile."""
    def refuse(*a, **k):
        raise AssertionError("secret key permissions must be set when the file is created, not after")
    for name in ("chmod", "fchmod", "lchmod"):
        if hasattr(os, name):
            monkeypatch.setattr(os, name, refuse)


def test_secret_keys_are_0600_from_the_first_byte(tmp_path, monkeypatch):
    _no_chmod(monkeypatch)
    old = os.umask(0)  # nothing masks the mode the file is created with: it alone decides
    try:
        paths = generate_keys(tmp_path / "k")
        host = generate_client_keys(tmp_path / "k", "node2")
    finally:
        os.umask(old)
    for secret in (paths.server_secret, paths.client_secret, host.client_secret):
        assert stat.S_IMODE(secret.stat().st_mode) == 0o600, secret
    assert stat.S_IMODE(paths.server_public.stat().st_mode) == 0o666  # public keys are public
    assert not list((tmp_path / "k").rglob("*.tmp"))


def test_per_host_keys_are_authorized_one_by_one(tmp_path):
    for name in ("node2", "node3"):
        generate_client_keys(tmp_path, name)  # the first one also makes the server keypair
    assert sorted(p.name for p in (tmp_path / AUTHORIZED_DIR).iterdir()) == ["node2.key", "node3.key"]
    own = {name: ClientKeys.load(tmp_path / CLIENTS_DIR / name) for name in ("node2", "node3")}
    assert own["node2"].public != own["node3"].public
    assert all(k.server_public == ServerKeys.load(tmp_path).public for k in own.values())
    with pytest.raises(FileExistsError, match="node2"):
        generate_client_keys(tmp_path, "node2")
    for bad in ("../x", "client", "", "a b"):
        with pytest.raises(ValueError, match="client name"):
            generate_client_keys(tmp_path, bad)
    cli = subprocess.run([sys.executable, "-m", "dist_tlc", "keys", str(tmp_path), "--client", "node4",
                          "--client", "no/such"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert cli.returncode == 2 and "client name 'no/such'" in cli.stderr
    assert not (tmp_path / CLIENTS_DIR / "node4").exists()  # a bad name writes nothing


def _gets_through(learner: LearnerEndpoint, actor: ActorEndpoint, version: int, seconds: float = 3.0) -> bool:
    actor.send(grad_msg(version=version))
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        got = learner.recv(timeout_ms=50)
        if got is not None and got.param_version == version:
            return True
    return False


def test_removing_a_hosts_public_key_revokes_it(tmp_path):
    for name in ("node2", "node3"):
        generate_client_keys(tmp_path, name)
    keys = {name: ClientKeys.load(tmp_path / CLIENTS_DIR / name) for name in ("node2", "node3")}

    def both(version: int) -> dict[str, bool]:
        with LearnerEndpoint(RUN, curve=ServerKeys.load(tmp_path)) as learner:
            out = {}
            for name, k in keys.items():
                with ActorEndpoint(RUN, learner.data_address, learner.param_address, curve=k) as actor:
                    out[name] = _gets_through(learner, actor, version, seconds=3.0 if not out else 1.5)
            return out

    assert both(1) == {"node2": True, "node3": True}
    (tmp_path / AUTHORIZED_DIR / "node3.key").unlink()
    assert both(2) == {"node2": True, "node3": False}  # the learner's next start refuses node3


def test_the_ssh_launcher_sends_each_host_its_own_keys(tmp_path):
    from test_forwarder import _fake_ssh_bin
    bin_dir, log = _fake_ssh_bin(tmp_path)
    generate_keys(tmp_path / "keys")
    generate_client_keys(tmp_path / "keys", "nodeB")
    out = subprocess.run(["bash", str(ROOT / "launch" / "ssh_actors.sh"), "--learner", "tcp://10.0.0.1:5555",
                          "--config", "a3c_tuned", "--workers", "1", "--keys", str(tmp_path / "keys"),
                          "--hosts", "nodeA nodeB"], env={"PATH": f"{bin_dir}:/usr/bin:/bin", "HOME": str(tmp_path)},
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    copies = {c[-1].split(":")[0]: c[2:-1] for c in (line.split("\0")[:-1] for line in log.read_text().splitlines()
                                                      if line) if c[0] == "scp"}
    assert copies["nodeA"] == [str(tmp_path / "keys" / f) for f in ("server.key", "client.key", "client.key_secret")]
    assert copies["nodeB"] == [str(tmp_path / "keys" / "clients" / "nodeB" / f)
                               for f in ("server.key", "client.key", "client.key_secret")]
