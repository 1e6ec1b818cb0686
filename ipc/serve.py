"""Several modules in one process: one loop that services them all.

Placement is configuration: the components of one robot (or of the whole
system) can share a process, each with its own :class:`ipc.Module`, and
:func:`serve` runs their loops together.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import zmq

from ipc.module import Module


def serve(
    modules: Sequence[Module], until: Callable[[], bool] | None = None, poll: float = 0.05
) -> None:
    """Service ``modules`` until ``until()`` is true (or forever), waiting on all their sockets."""
    poller = zmq.Poller()
    for m in modules:
        poller.register(m._sock, zmq.POLLIN)
    while until is None or not until():
        busy = 0
        for m in modules:
            busy += m.listen(0)
        if busy:
            continue
        waits = [w for m in modules if (w := m._wait_time(poll)) is not None]
        poller.poll(min(waits, default=poll) * 1000)
