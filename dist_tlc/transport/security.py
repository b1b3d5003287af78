"""ZeroMQ CURVE keys: generate them once, load them on the learner (server) and actors (clients).

Layout of a key directory (what `python launch/keys.py DIR` writes):
    server.key, server.key_secret      learner keypair (copy server.key to every actor host)
    client.key, client.key_secret      actor keypair (copy to every actor host)
    authorized_clients/client.key      public keys the learner accepts
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import zmq
import zmq.auth

AUTHORIZED_DIR = "authorized_clients"


@dataclass(frozen=True)
class KeyPaths:
    server_public: Path
    server_secret: Path
    client_public: Path
    client_secret: Path
    authorized_dir: Path


def _require_curve() -> None:
    if not zmq.has("curve"):
        raise RuntimeError("this libzmq was built without CURVE support; "
                           "install a pyzmq wheel built with libsodium")


def generate_keys(directory: str | os.PathLike, overwrite: bool = False) -> KeyPaths:
    """Write a server and a client keypair plus authorized_clients/ into `directory`."""
    _require_curve()
    d = Path(directory)
    paths = KeyPaths(d / "server.key", d / "server.key_secret", d / "client.key",
                     d / "client.key_secret", d / AUTHORIZED_DIR)
    authorized_copy = paths.authorized_dir / "client.key"
    existing = [p for p in (paths.server_public, paths.server_secret, paths.client_public,
                            paths.client_secret, authorized_copy) if p.exists()]
    if existing and not overwrite:  # silently replacing keys would lock out every deployed actor
        raise FileExistsError(f"keys already exist: {', '.join(map(str, existing))}; "
                              "pass overwrite=True to replace them")
    paths.authorized_dir.mkdir(parents=True, exist_ok=True)
    for name in ("server", "client"):
        _, secret = zmq.auth.create_certificates(d, name)
        os.chmod(secret, 0o600)  # a secret key readable by others is no secret
    shutil.copyfile(paths.client_public, authorized_copy)
    return paths


def _load(path: Path, want_secret: bool) -> tuple[bytes, bytes | None]:
    if not path.is_file():
        raise FileNotFoundError(f"CURVE key file not found: {path} "
                                "(generate keys with `python launch/keys.py DIR`)")
    public, secret = zmq.auth.load_certificate(path)
    if want_secret and not secret:
        raise ValueError(f"{path} holds no secret key; expected a .key_secret file")
    return public, secret


@dataclass(frozen=True)
class ServerKeys:
    """Learner side: its keypair and the folder of client public keys it accepts."""
    public: bytes
    secret: bytes = field(repr=False)  # keep secrets out of logs and tracebacks
    authorized_dir: Path

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "ServerKeys":
        _require_curve()
        d = Path(directory)
        public, secret = _load(d / "server.key_secret", want_secret=True)
        authorized = d / AUTHORIZED_DIR
        if not authorized.is_dir():
            raise FileNotFoundError(f"authorized clients folder not found: {authorized}")
        if not any(authorized.glob("*.key")):  # nobody could connect: fail now, not with a silent learner
            raise FileNotFoundError(f"no client public keys (*.key) in {authorized}")
        return cls(public=public, secret=secret, authorized_dir=authorized)


@dataclass(frozen=True)
class ClientKeys:
    """Actor side: its keypair and the learner's public key."""
    public: bytes
    secret: bytes = field(repr=False)
    server_public: bytes

    @classmethod
    def load(cls, directory: str | os.PathLike,
             server_public_key_path: str | os.PathLike | None = None) -> "ClientKeys":
        _require_curve()
        d = Path(directory)
        public, secret = _load(d / "client.key_secret", want_secret=True)
        server_path = Path(server_public_key_path) if server_public_key_path else d / "server.key"
        server_public, _ = _load(server_path, want_secret=False)
        return cls(public=public, secret=secret, server_public=server_public)
