"""Several modules in one process: one loop that services them all.

Placement is configuration: the components of one robot (or of the whole
system) can share a process, each with its own :class:`ipc.Module`, and
:func:`serve` runs their loops together.
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence

import zmq

from ipc.module import Module


def serve(
    modules: Sequence[Module],
    until: Callable[[], bool] | None = None,
    poll: float = 0.05,
    tick: Callable[[], object] | None = None,
) -> None:
    """Service ``modules`` until ``until()`` is true (or forever), waiting on all their sockets.

    ``tick`` is called every round (an executive's agenda, for instance).
    """
    poller = zmq.Poller()
    for m in modules:
        poller.register(m._sock, zmq.POLLIN)
    while until is None or not until():
        busy = 0
        for m in modules:
            busy += m.listen(0)
        if tick is not None:
            tick()
        if busy:
            continue
        waits = [w for m in modules if (w := m._wait_time(poll)) is not None]
        poller.poll(max(0.0, min(waits, default=poll)) * 1000)  # negative: forever, to zmq


def run(
    modules: Module | Sequence[Module],
    loop: Callable[[], None] | None = None,
    tick: Callable[[], object] | None = None,
) -> int:
    """A process's main loop: run ``loop`` (default: dispatch the modules) until Ctrl-C or
    SIGTERM, then close the modules (so they say goodbye). Returns the exit code (0)."""

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    mods = [modules] if isinstance(modules, Module) else list(modules)
    try:
        if loop is not None:
            loop()
        elif len(mods) == 1:
            mods[0].dispatch()
        else:
            serve(mods, tick=tick)
    except KeyboardInterrupt:
        pass
    finally:
        for m in mods:
            m.close()
    return 0
