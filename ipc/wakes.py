"""Central's wake-ups: a module asleep until a simulated time is handed that time's tick.

A module on an on-demand simulated clock (:func:`ipc.lockstep_clock`) needs the clock's
ticks only for its timers. Subscribed to every tick while any timer was pending, each
such module took, and answered, every step's tick: on a site of 10 ladders some 200
modules a step, most with a timer tens of seconds away (a goal's timeout). Instead it
tells central when its next timer is due (``protocol.WAKE``), and central hands it the
first tick at or after that time, as the subscription would have: its timer fires in the
same step, and in no step between is it woken.
"""

from __future__ import annotations

import heapq
import itertools


class Wakes:
    """When each module wants its next tick (simulated seconds), soonest first."""

    def __init__(self) -> None:
        self._at: dict[bytes, tuple[float, int]] = {}  # ident -> (time, its entry's number)
        self._heap: list[tuple[float, int, bytes]] = []  # stale entries skipped when popped
        self._numbers = itertools.count()

    def __len__(self) -> int:
        return len(self._at)

    def set(self, ident: bytes, at: float | None) -> None:
        """Wake ``ident`` at the first tick at or after ``at`` (None: at none)."""
        if at is None:
            self._at.pop(ident, None)
            return
        n = next(self._numbers)
        self._at[ident] = (at, n)
        heapq.heappush(self._heap, (at, n, ident))
        if len(self._heap) > 4 * len(self._at) + 64:  # mostly stale: rebuilt
            self._heap = [(t, k, i) for i, (t, k) in self._at.items()]
            heapq.heapify(self._heap)

    def forget(self, ident: bytes) -> None:
        """``ident`` left: no wake for it."""
        self._at.pop(ident, None)

    def due(self, now: float) -> list[bytes]:
        """The modules to wake with a tick of time ``now`` (each then asleep until it asks
        again), in the order they asked to be woken by (time, then asking)."""
        heap, at, out = self._heap, self._at, []
        while heap and heap[0][0] <= now:
            t, n, ident = heapq.heappop(heap)
            if at.get(ident) == (t, n):
                del at[ident]
                out.append(ident)
        return out
