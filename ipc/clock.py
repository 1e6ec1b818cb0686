"""The clock interface that every timer, timeout and delay reads.

Two clocks:

- :class:`WallClock`: real time (``time.monotonic``), as on real robots.
- :class:`SimClock`: simulated time taken from :class:`ipc.protocol.ClockTick`
  messages on the bus (the simulator publishes them). Time stands still
  between ticks, so timers fire only when the simulation advances.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Protocol

from ipc.protocol import ClockTick

if TYPE_CHECKING:
    from ipc.module import Envelope, Module


class Clock(Protocol):
    """What the bus needs of a clock."""

    def now(self) -> float:
        """Seconds on this clock."""
        ...

    def wall_delay(self, deadline: float) -> float | None:
        """Wall seconds until ``deadline`` on this clock, or None if unknown (simulated time)."""
        ...


class WallClock:
    """Real elapsed time, from ``time.monotonic``."""

    simulated = False

    def now(self) -> float:
        return time.monotonic()

    def wall_delay(self, deadline: float) -> float | None:
        return max(0.0, deadline - time.monotonic())


class SimClock:
    """Simulated time, advanced by ClockTick messages on the bus.

    Attach it to a module with ``Module(..., clock=SimClock())``: the module
    subscribes it to ``ipc.ClockTick`` (queue length 1). Before the first
    tick ``now()`` is 0.0.

    Every data message also carries its sender's simulated time, and the
    clock takes it too (:meth:`observe`): a module is never behind what it
    receives, even between ticks.

    Args:
        message: another message type to take the time from (it needs ``time``
            and ``step`` fields), e.g. the simulator's pose snapshot for a
            controller that needs nothing else; the clock then subscribes to it.
        on_demand: subscribe to the ticks only while the module needs them: it
            has timers pending, or holds the clock (:meth:`ipc.Module.hold_clock`).
            In lockstep, a module that is not woken every step is what makes the
            step short when most of a system is idle.
    """

    simulated = True

    def __init__(self, message: type = ClockTick, on_demand: bool = False) -> None:
        self._now = 0.0
        self.step = -1
        self.message = message
        self.on_demand = on_demand

    def now(self) -> float:
        return self._now

    def wall_delay(self, deadline: float) -> float | None:
        return None

    def observe(self, sim_time: float) -> None:
        """Move on to ``sim_time`` (from a message header) if it is later."""
        if sim_time > self._now:
            self._now = sim_time

    def attach(self, module: Module) -> None:
        """Subscribe this clock to the ticks on ``module``'s bus."""
        module.subscribe(self.message, self._on_tick, queue_length=1)

    def detach(self, module: Module) -> None:
        """Stop taking ticks on ``module``'s bus."""
        module.unsubscribe(self.message, self._on_tick)

    def _on_tick(self, tick: Any, env: Envelope) -> None:
        # Time never runs backwards, even if a stale tick slips through.
        if tick.time >= self._now:
            self._now = tick.time
            self.step = tick.step


def lockstep_clock(lockstep: bool, message: type = ClockTick) -> SimClock | None:
    """The clock of a system component: simulated and on demand in lockstep (ticks only
    while it needs them), None (the wall clock) otherwise."""
    return SimClock(message, on_demand=True) if lockstep else None
