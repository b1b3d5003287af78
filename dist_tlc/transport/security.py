"""ZeroMQ CURVE keys: generate them once, load them on the learner (server) and actors (clients).

Layout of a key directory (what `dist-tlc keys DIR [--client NAME ...]` writes):
    server.key, server.key_secret      learner keypair (copy server.key to every actor host)
    client.key, client.key_secret      the shared actor keypair (copy to every actor host)
    clients/NAME/                      with --client NAME: one host's own folder, ready to copy to
                                       it (client.key, client.key_secret, server.key)
    authorized_clients/*.key           public keys the learner accepts: client.key, NAME.key, ...
Removing authorized_clients/NAME.key revokes host NAME: the learner loads the folder when it
starts, so from its next start (a --resume on the same ports, which every actor reconnects to)
that host is refused at the handshake. Secret key files are created 0600 from their first byte.
"""
from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import zmq
import zmq.auth

from ..atomic import atomic_write

AUTHORIZED_DIR = "authorized_clients"
CLIENTS_DIR = "clients"
SHARED_CLIENT = "client"  # the shared keypair's name (authorized_clients/client.key)
HOST_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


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


def _refuse_existing(paths: list[Path], overwrite: bool) -> None:
    existing = [p for p in paths if p.exists()]
    if existing and not overwrite:  # silently replacing keys would lock out every deployed actor
        raise FileExistsError(f"keys already exist: {', '.join(map(str, existing))}; "
                              "pass overwrite=True to replace them")


def _write_keypair(folder: Path, name: str, overwrite: bool) -> tuple[Path, Path]:
    """folder/name.key and folder/name.key_secret in pyzmq's certificate format (what
    zmq.auth.load_certificate reads). The secret file is created with mode 0o600 and O_EXCL
    (atomic_write), so it is never readable by others, not even between its creation and a chmod."""
    public, secret = (k.decode() for k in zmq.curve_keypair())
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    body = f'metadata\ncurve\n    public-key = "{public}"\n'
    public_path, secret_path = folder / f"{name}.key", folder / f"{name}.key_secret"
    atomic_write(secret_path, f"#   ZeroMQ CURVE **Secret** Certificate ({stamp}, dist_tlc)\n"
                              "#   DO NOT PROVIDE THIS FILE TO OTHER USERS nor change its permissions.\n\n"
                              f'{body}    secret-key = "{secret}"\n', mode=0o600, exclusive=not overwrite)
    atomic_write(public_path, f"#   ZeroMQ CURVE Public Certificate ({stamp}, dist_tlc)\n"
                              "#   Exchange securely, or use a secure mechanism to verify the contents\n"
                              f"#   of this file after exchange.\n\n{body}", exclusive=not overwrite)
    return public_path, secret_path


def generate_keys(directory: str | os.PathLike, overwrite: bool = False) -> KeyPaths:
    """Write a server and a client keypair plus authorized_clients/ into `directory`."""
    _require_curve()
    d = Path(directory)
    paths = KeyPaths(d / "server.key", d / "server.key_secret", d / "client.key",
                     d / "client.key_secret", d / AUTHORIZED_DIR)
    authorized_copy = paths.authorized_dir / f"{SHARED_CLIENT}.key"
    _refuse_existing([paths.server_public, paths.server_secret, paths.client_public, paths.client_secret,
                      authorized_copy], overwrite)
    paths.authorized_dir.mkdir(parents=True, exist_ok=True)
    for name in ("server", SHARED_CLIENT):
        _write_keypair(d, name, overwrite)
    atomic_write(authorized_copy, paths.client_public.read_bytes())
    return paths


def check_client_name(name: str) -> None:
    """ValueError unless `name` can name a host's keys (a file and a folder name)."""
    if not HOST_NAME.fullmatch(name) or name == SHARED_CLIENT:
        raise ValueError(f"client name {name!r}: use letters, digits, '.', '_' or '-' (a host name), "
                         f"not {SHARED_CLIENT!r}")


def generate_client_keys(directory: str | os.PathLike, name: str, overwrite: bool = False) -> KeyPaths:
    """One actor host's own keypair: `directory`/clients/NAME/ holds what that host needs
    (client.key, client.key_secret, server.key: point its transport.keys_dir there), and
    authorized_clients/NAME.key lets the learner accept it; deleting that file revokes the host
    (from the learner's next start). The server keypair is made first if `directory` has none."""
    _require_curve()
    check_client_name(name)
    d = Path(directory)
    host = d / CLIENTS_DIR / name
    authorized = d / AUTHORIZED_DIR
    _refuse_existing([host / "client.key", host / "client.key_secret", authorized / f"{name}.key"], overwrite)
    authorized.mkdir(parents=True, exist_ok=True)
    if not (d / "server.key_secret").is_file():
        _write_keypair(d, "server", overwrite=False)
    host.mkdir(parents=True, exist_ok=True, mode=0o700)
    public, secret = _write_keypair(host, SHARED_CLIENT, overwrite)
    atomic_write(host / "server.key", (d / "server.key").read_bytes(), exclusive=False)
    atomic_write(authorized / f"{name}.key", public.read_bytes(), exclusive=False)
    return KeyPaths(d / "server.key", d / "server.key_secret", public, secret, authorized)


def _load(path: Path, want_secret: bool) -> tuple[bytes, bytes | None]:
    if not path.is_file():
        raise FileNotFoundError(f"CURVE key file not found: {path} "
                                "(generate keys with `dist-tlc keys DIR`)")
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
