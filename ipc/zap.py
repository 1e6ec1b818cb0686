"""Central's ZAP handler: who may connect under CURVE (the key files, :mod:`ipc.auth`).

A module of its own so that only central imports pyzmq's authenticator thread (and
the asyncio it needs): a module's process does not carry it.
"""

from __future__ import annotations

from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator
from zmq.utils import z85

from ipc.auth import CENTRAL_KEY


class KeyAuthenticator(ThreadAuthenticator):
    """The ZAP handler central runs: lets in the public keys of a key folder, and names
    each connection (its ``User-Id``) for its key's file."""

    def __init__(self, context: zmq.Context, directory: str | Path) -> None:
        super().__init__(context)
        self.directory = Path(directory)
        self._names: dict[bytes, str] = {}
        for path in sorted(self.directory.glob("*.key")):
            public, _ = zmq.auth.load_certificate(path)
            if public and path.stem != CENTRAL_KEY:
                self._names[public] = path.stem

    def start(self) -> None:
        super().start()
        self.configure_curve(domain="*", location=str(self.directory))
        # configure_curve allows every *.key there; central's own is not a client's.
        central = self.directory / f"{CENTRAL_KEY}.key"
        if central.exists():
            self.certs["*"].pop(zmq.auth.load_certificate(central)[0], None)

    def curve_user_id(self, client_public_key: bytes) -> str:
        return self._names.get(z85.encode(client_public_key), "")
