"""The clock interface: wall time, or simulated time from ClockTick messages on the bus."""

from __future__ import annotations

import pytest

import ipc
from tests.ipc.msgs import Ping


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


def test_every_message_carries_the_senders_simulated_time(central_thread) -> None:
    _, address = central_thread
    sim_clock, ctl_clock = ipc.SimClock(), ipc.SimClock(on_demand=True)  # ctl: no ticks
    with (
        ipc.Module("sim", address, clock=sim_clock) as sim,
        ipc.Module("ctl", address, clock=ctl_clock) as ctl,
        ipc.Module("wall", address) as wall,
    ):
        got: list[float] = []
        ctl.subscribe(Ping, lambda m, e: got.append(ctl_clock.now()))
        sim.subscribe(ipc.ClockTick, lambda m, e: None)
        ctl.listen(0.05)
        # The sender is at 7.5 s (it took a tick); the receiver never saw a tick.
        wall.publish(ipc.ClockTick(time=7.5, step=375))
        while sim_clock.now() != 7.5:
            sim.listen(0.05)
        sim.publish(Ping(1))
        while not got:
            ctl.listen(0.05)
        assert got == [7.5] and ctl_clock.step == -1
        # A sender on the wall clock says nothing of simulated time.
        wall.publish(Ping(2))
        while len(got) < 2:
            ctl.listen(0.05)
        assert got == [7.5, 7.5]


def test_an_on_demand_clock_takes_ticks_only_while_timers_are_pending(central_thread) -> None:
    _, address = central_thread
    clock = ipc.SimClock(on_demand=True)
    with ipc.Module("sim", address) as sim, ipc.Module("ctl", address, clock=clock) as ctl:
        pings: list[int] = []
        ticks: list[int] = []  # the steps whose tick reached ctl
        ctl.subscribe(Ping, lambda m, e: pings.append(m.n))
        ctl.listen(0.05)

        def tick(step: int) -> None:
            ctl.system_counts()  # central has what ctl sent (subscriptions) before this
            before = ctl.counts.received
            sim.publish(ipc.ClockTick(time=step * 0.1, step=step))
            sim.publish(Ping(step))  # after the tick: once it is here, so is the tick
            while not pings or pings[-1] != step:
                ctl.listen(0.05)
            if ctl.counts.received - before == 2:
                ticks.append(step)

        for step in range(1, 4):  # no timer: the ticks are not even delivered
            tick(step)
        assert ticks == [] and ctl.counts.received == 3 and clock.now() == 0.0
        fired: list[float] = []
        ctl.call_later(0.25, lambda t, now: fired.append(now))  # due at 0.25 s
        ctl.call_later(0.55, lambda t, now: fired.append(now))  # and at 0.55 s
        for step in range(4, 9):
            tick(step)
        # Woken by central with the first tick at or past each timer's time, and by no other
        # (ipc/wakes.py): the timers fire in the steps they would with every tick taken.
        assert [round(t, 6) for t in fired] == [0.4, 0.6]
        assert ticks == [4, 6]
        ctl.hold_clock(True)  # held: every tick, timers or not
        for step in range(9, 12):
            tick(step)
        assert ticks == [4, 6, 9, 10, 11]
        ctl.hold_clock(False)
        tick(12)
        assert ticks == [4, 6, 9, 10, 11]
        with pytest.raises(ipc.IpcError, match="without a hold"):
            ctl.hold_clock(False)


def test_holding_a_wall_clock_changes_nothing(central_thread) -> None:
    # A component written for lockstep (a controller holds its clock while it has a goal)
    # runs unchanged in realtime, on the wall clock.
    _, address = central_thread
    with ipc.Module("ctl", address) as ctl:
        ctl.hold_clock(True)
        ctl.hold_clock(False)
        with pytest.raises(ipc.IpcError, match="without a hold"):
            ctl.hold_clock(False)
