"""Timers for the bus event loop: periodic, one-shot, or N times; removable by reference."""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass(eq=False)
class Timer:
    """A scheduled callback. Keep it to cancel: ``timer.cancel()`` or ``module.remove_timer``.

    Attributes:
        interval: seconds between firings, on the module's clock.
        remaining: firings left (None: forever).
        fired: how many times it has fired.
    """

    interval: float
    handler: Callable[[Timer, float], None]
    remaining: int | None
    deadline: float
    fired: int = 0
    active: bool = True
    _order: int = field(default=0, repr=False)

    def cancel(self) -> None:
        """Stop the timer; it will not fire again."""
        self.active = False


class TimerQueue:
    """Timers ordered by deadline (ties in creation order, so firing is deterministic)."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Timer]] = []
        self._ids = itertools.count()

    def add(
        self,
        now: float,
        interval: float,
        handler: Callable[[Timer, float], None],
        count: int | None,
        delay: float | None = None,
    ) -> Timer:
        if interval < 0 or (delay is not None and delay < 0):
            raise ValueError(f"timer interval must be >= 0 s, got {interval}")
        if count is not None and count < 1:
            raise ValueError(f"timer count must be >= 1 or None (forever), got {count}")
        first = now + (interval if delay is None else delay)
        t = Timer(interval, handler, count, first, _order=next(self._ids))
        heapq.heappush(self._heap, (first, t._order, t))
        return t

    def next_deadline(self) -> float | None:
        while self._heap and not self._heap[0][2].active:
            heapq.heappop(self._heap)
        return self._heap[0][0] if self._heap else None

    def fire_due(self, now: float) -> int:
        """Run every timer whose deadline has come; return how many ran."""
        n = 0
        heap = self._heap
        while heap and heap[0][0] <= now:
            deadline, _order, t = heapq.heappop(heap)
            if not t.active:
                continue
            t.fired += 1
            if t.remaining is not None:
                t.remaining -= 1
                if t.remaining <= 0:
                    t.active = False
            if t.active:
                # Next deadline from the scheduled one, not from now: no drift.
                t.deadline = max(deadline + t.interval, now) if t.interval > 0 else now
                if t.interval == 0:
                    t.deadline = now + 1e-9
                heapq.heappush(heap, (t.deadline, t._order, t))
            t.handler(t, now)
            n += 1
        return n

    def __len__(self) -> int:
        return sum(1 for _, _, t in self._heap if t.active)
