"""CURVE authentication for the bus: keys, the allow-list, and which names a key may take.

A key folder (made by :func:`make_keys`, or ``syndicate keys DIR NAME...``) holds
ZeroMQ certificates in the usual form: ``NAME.key`` (the public key) and
``NAME.key_secret`` (both keys; mode 0600). ``central`` is central's own.

- Central (``Central(keys=DIR)``, ``syndicate central --keys DIR``) encrypts its
  socket with CURVE and lets in only the public keys in DIR: a ZAP handler
  (pyzmq's :class:`zmq.auth.thread.ThreadAuthenticator`) checks each connection's
  key before a single frame of it is read.
- A module (``Module(keys=DIR)``, or ``$SYNDICATE_KEYS``) connects with the key
  named for it: its own name, else the name up to its last dot, and so on
  (``c1.controller`` uses ``c1.controller``, else ``c1``). A key may take only
  the names it is named for: ``c1`` takes ``c1`` and ``c1.*``, nothing else,
  so a robot's key cannot speak as the leader.

On one host the folder stays with the user (0700). Across hosts, copy to each
host only ``central.key`` and the secret keys of the modules that run there,
and to central's host only the public keys (docs/reliability.md).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import zmq
import zmq.auth

from ipc.errors import ConnectError

KEYS_ENV = "SYNDICATE_KEYS"
CENTRAL_KEY = "central"


def make_keys(directory: str | Path, names: Iterable[str]) -> list[Path]:
    """Make a key pair for central (if there is none) and for each of ``names``.

    Returns the public key files made. An existing pair is kept (keys are not
    silently replaced: remove the files to renew one).

    Raises:
        ValueError: a name that cannot be a file name.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    directory.chmod(0o700)
    made = []
    for name in [CENTRAL_KEY, *names]:
        if not name or "/" in name or name.startswith("."):
            raise ValueError(f"keys: {name!r} cannot name a key (no '/', no leading '.')")
        if (directory / f"{name}.key_secret").exists():
            continue
        public, secret = zmq.auth.create_certificates(directory, name)
        Path(secret).chmod(0o600)
        made.append(Path(public))
    return made


def key_names(module_name: str) -> list[str]:
    """The key names a module may use, most specific first (``a.b.c``, ``a.b``, ``a``)."""
    parts = module_name.split(".")
    return [".".join(parts[:i]) for i in range(len(parts), 0, -1)]


def may_take(key_name: str, module_name: str) -> bool:
    """Whether the key named ``key_name`` may register ``module_name``."""
    return module_name == key_name or module_name.startswith(key_name + ".")


def client_keys(directory: str | Path, module_name: str) -> tuple[bytes, bytes, bytes]:
    """(public, secret, central's public) for ``module_name`` from a key folder.

    Raises:
        ConnectError: the folder has no key for the module, or no ``central.key``.
    """
    directory = Path(directory)
    server = directory / f"{CENTRAL_KEY}.key"
    if not server.exists():
        raise ConnectError(f"module {module_name!r}: no {server} (central's public key)")
    for name in key_names(module_name):
        path = directory / f"{name}.key_secret"
        if path.exists():
            public, secret = zmq.auth.load_certificate(path)
            assert secret is not None
            return public, secret, zmq.auth.load_certificate(server)[0]
    tried = ", ".join(f"{n}.key_secret" for n in key_names(module_name))
    raise ConnectError(f"module {module_name!r}: no key in {directory} (looked for {tried})")


def check_private(directory: str | Path) -> None:
    """Refuse a key folder that others may read or write, as ssh refuses a private key that
    is not private: the folder must have no group or other access, and no secret key in it
    may be readable by anyone but its owner.

    Raises:
        ValueError: naming the folder or the file and its mode, and the fix.
    """
    directory = Path(directory)
    mode = directory.stat().st_mode & 0o777
    if mode & 0o077:
        raise ValueError(
            f"{directory}: the key folder is open to others (mode {mode:04o}); "
            f"make it private: chmod 700 {directory}"
        )
    for secret in sorted(directory.glob("*.key_secret")):
        mode = secret.stat().st_mode & 0o777
        if mode & 0o077:
            raise ValueError(
                f"{secret}: a secret key readable by others (mode {mode:04o}); "
                f"make it private: chmod 600 {secret}"
            )


def server_keys(directory: str | Path) -> tuple[bytes, bytes]:
    """Central's (public, secret) keys, from a folder that is private (:func:`check_private`).

    Raises:
        ValueError: the folder has no ``central.key_secret``, or it is not private.
    """
    path = Path(directory) / f"{CENTRAL_KEY}.key_secret"
    if not path.exists():
        raise ValueError(f"{path}: central has no secret key here (make it: syndicate keys DIR)")
    check_private(directory)
    public, secret = zmq.auth.load_certificate(path)
    assert secret is not None
    return public, secret


def apply_client_keys(sock: zmq.Socket, keys: tuple[bytes, bytes, bytes]) -> None:
    """Make ``sock`` a CURVE client with (public, secret, server) keys."""
    public, secret, server = keys
    sock.curve_publickey, sock.curve_secretkey, sock.curve_serverkey = public, secret, server


def keys_from_env() -> str | None:
    """The key folder named by ``$SYNDICATE_KEYS``, if any."""
    return os.environ.get(KEYS_ENV) or None
