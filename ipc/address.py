"""Where central is: one address, from an argument or the environment.

Addresses are ZeroMQ endpoints and choose the transport:

- ``tcp://127.0.0.1:1381``: TCP (the default; 1381 is the port of CMU's central),
- ``ipc:///tmp/central.sock`` (or ``unix:///tmp/central.sock``): a Unix socket,
- ``inproc://central``: in-process (central and every module in one process).
"""

from __future__ import annotations

import os

ENV_VAR = "SYNDICATE_CENTRAL"
DEFAULT_ADDRESS = "tcp://127.0.0.1:1381"
_SCHEMES = ("tcp://", "ipc://", "inproc://")


def central_address(address: str | None = None) -> str:
    """Resolve the central address: the argument, else ``$SYNDICATE_CENTRAL``, else the default.

    Raises:
        ValueError: the address names no transport we know.
    """
    addr = address or os.environ.get(ENV_VAR) or DEFAULT_ADDRESS
    if addr.startswith("unix://"):
        addr = "ipc://" + addr[len("unix://") :]
    if not addr.startswith(_SCHEMES):
        raise ValueError(
            f"central address {addr!r}: expected tcp://HOST:PORT, ipc:///PATH, unix:///PATH "
            f"or inproc://NAME (set by argument or ${ENV_VAR})"
        )
    return addr
