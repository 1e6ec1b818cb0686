"""The clock interface: wall time, or simulated time from ClockTick messages on the bus."""

from __future__ import annotations

import ipc


def test_sim_clock_timers_fire_only_as_ticks_advance(central_thread) -> None:
    _, address = central_thread
    clock = ipc.SimClock()
    with ipc.Module("sim", address) as sim, ipc.Module("ctl", address, clock=clock) as ctl:
        fired: list[float] = []
        ctl.add_timer(1.0, lambda t, now: fired.append(now))
        ctl.listen(0.05)
        # Plenty of wall time passes; no simulated time does.
        for _ in range(5):
            ctl.listen(0.05)
        assert fired == [] and clock.now() == 0.0
        for step in range(1, 26):
            sim.publish(ipc.ClockTick(time=step * 0.1, step=step))
            # One tick per listen: as a lockstep loop would.
            while clock.step < step:
                ctl.listen(0.05)
        print(fired)
        assert [round(t, 6) for t in fired] == [1.0, 2.0]
        assert abs(clock.now() - 2.5) < 1e-9


def test_sim_clock_never_runs_backwards(central_thread) -> None:
    _, address = central_thread
    clock = ipc.SimClock()
    with ipc.Module("sim", address) as sim, ipc.Module("ctl", address, clock=clock) as ctl:
        ctl.listen(0.05)
        sim.publish(ipc.ClockTick(time=5.0, step=5))
        while clock.now() != 5.0:
            ctl.listen(0.05)
        sim.publish(ipc.ClockTick(time=3.0, step=3))
        for _ in range(5):
            ctl.listen(0.05)
        assert ctl.counts.handled == 2
        assert clock.now() == 5.0


def test_wall_clock_is_monotonic() -> None:
    c = ipc.WallClock()
    a = c.now()
    b = c.now()
    assert b >= a
    assert c.wall_delay(a - 1) == 0.0
