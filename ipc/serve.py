"""Several modules in one process: one loop that services them all.

Placement is configuration: the components of one robot (or of the whole
system) can share a process, each with its own :class:`ipc.Module`, and
:func:`serve` runs their loops together.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable, Sequence

import zmq

from ipc.module import Module

# How often every module is stepped whatever it says it wants (a net: what it wants is
# all that a step does). At every 0.05 s, on a site of 10 ladders in one process, these
# sweeps were half of all module steps: 214 modules each time, most with nothing to do.
SWEEP_S = 1.0


def serve(
    modules: Sequence[Module],
    until: Callable[[], bool] | None = None,
    poll: float = 0.05,
    tick: Callable[[], object] | None = None,
    sweep: float = SWEEP_S,
) -> None:
    """Service ``modules`` until ``until()`` is true (or forever), waiting on all their sockets.

    ``tick`` is called every round (an executive's agenda, for instance:
    :meth:`tdl.Executive.run_agenda`). Each round
    steps only the modules with something to do (a frame waiting on the socket, work
    queued, a timer due, counts to report: :meth:`Module._wants_step`), found by one poll
    of every socket at once; every module is stepped at least each ``sweep`` seconds all
    the same. (Stepping all 25 modules of the one-process demo every round took most of
    its time.) A round with nothing to do waits up to ``poll`` seconds.
    """
    poller = zmq.Poller()
    owner = {}
    for m in modules:
        poller.register(m._sock, zmq.POLLIN)
        owner[m._sock] = m
    due = list(modules)
    swept = time.monotonic()
    while until is None or not until():
        busy = 0
        for m in due:
            busy += m.listen(0)
        if tick is not None:
            tick()
        ready = {owner[s] for s, _ in poller.poll(0)}
        wants = {m: m._wants_step() for m in modules}
        now = time.monotonic()
        if now - swept >= sweep:
            due, swept = list(modules), now
        else:
            due = [m for m in modules if m in ready or wants[m]]
        if busy or ready or 2 in wants.values():
            continue
        waits = [w for m in modules if (w := m._wait_time(poll)) is not None]
        # zmq takes a negative timeout as "forever"; woken, only the modules whose socket
        # is ready, or whose timers are due, are stepped (each step of an idle module is a
        # poll of its socket: most of a round, with 25 modules).
        woke = {owner[s] for s, _ in poller.poll(max(0.0, min(waits, default=poll)) * 1000)}
        due = [m for m in modules if m in woke or m._wants_step()]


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
