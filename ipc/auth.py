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


def server_keys(directory: str | Path) -> tuple[bytes, bytes]:
    """Central's (public, secret) keys.

    Raises:
        ValueError: the folder has no ``central.key_secret``.
    """
    path = Path(directory) / f"{CENTRAL_KEY}.key_secret"
    if not path.exists():
        raise ValueError(f"{path}: central has no secret key here (make it: syndicate keys DIR)")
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
