"""The cheapest pyzmq calls for the bus's hot paths (central's loop, a module's sends and
receives).

Measured on this machine (pyzmq 27, libzmq 4.3), a call each:

- ``Socket.send`` is a Python wrapper (draft sockets' ``routing_id`` and ``group``) over
  the Cython send: 0.75 us against 0.31 us for the Cython send called directly, with int
  flags (pyzmq's flags are enum members, slower to pass);
- ``getsockopt(EVENTS)``, to know whether more has arrived, costs 1.5 to 2 us, and
  ``getsockopt(RCVMORE)`` 1 us; a ``zmq.Again`` raised by an empty non-blocking receive 3.2
  us; a receive 0.3 us, and a receive as a ``Frame`` (whose ``more`` says whether a part
  follows) 1 us.

So a loop that takes whatever has arrived asks the socket's events once, after its first
frame, and if more is waiting reads on without asking until the receive comes back empty:
one event check when traffic is light, one ``Again`` per pass when it is heavy.
"""

from __future__ import annotations

from collections.abc import Callable

import zmq
import zmq.backend

from ipc import protocol as P

NOBLOCK = int(zmq.NOBLOCK)
SNDMORE = int(zmq.SNDMORE)
_EVENTS = int(zmq.EVENTS)
_POLLIN = int(zmq.POLLIN)

_send: Callable[..., object] = zmq.backend.Socket.send  # (sock, data, flags): no sugar


def send(sock: zmq.Socket, frame: bytes, flags: int = 0) -> None:
    """Send ``frame`` on ``sock`` with pyzmq's Cython send (``flags``: ints, such as
    :data:`NOBLOCK`), as ``sock.send`` would.

    Raises:
        zmq.Again: not sent within the socket's send timeout (or at once, with NOBLOCK).
    """
    _send(sock, frame, flags)


def send_to(sock: zmq.Socket, rid: bytes, frame: bytes) -> None:
    """Send ``frame`` to the peer ``rid`` of a ROUTER, without blocking.

    Raises:
        zmq.Again: the peer's queue is full.
        zmq.ZMQError: the peer is not connected (``ROUTER_MANDATORY``).
    """
    _send(sock, rid, SNDMORE | NOBLOCK)
    _send(sock, frame, NOBLOCK)


def more_waiting(sock: zmq.Socket) -> bool:
    """Whether a receive on ``sock`` would find something now."""
    return bool(sock.getsockopt(_EVENTS) & _POLLIN)


def zmtp_heartbeats(sock: zmq.Socket, timeout: float) -> None:
    """Ping ``sock``'s peers every :data:`ipc.protocol.ZMTP_PING_IVL_MS` and close a
    connection whose peer answers nothing for ``timeout`` seconds (libzmq's ZMTP
    heartbeats, in its I/O thread; tcp:// and ipc://: inproc has no connection to lose)."""
    sock.setsockopt(zmq.HEARTBEAT_IVL, P.ZMTP_PING_IVL_MS)
    sock.setsockopt(zmq.HEARTBEAT_TIMEOUT, int(timeout * 1000))
