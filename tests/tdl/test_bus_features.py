"""The executive on a bus: simulated time, commands that wait on queries, the event stream,
and the tree displays."""

from __future__ import annotations

import pytest

import ipc
from tdl import PREVIOUS, Executive, TaskError, UnhandledFailure, command, goal
from tdl.messages import NodeEvent
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong


@command
def nap(ctx, seconds: float):
    t0 = ctx.now()
    yield ctx.sleep(seconds)
    return ctx.now() - t0


def test_timers_read_the_simulated_clock(central_thread) -> None:
    _, address = central_thread
    clock = ipc.SimClock()
    with ipc.Module("sim", address) as sim, ipc.Module("exec", address, clock=clock) as bus:
        ex = Executive(bus)
        node = ex.spawn(nap(1.0))
        for _ in range(10):
            ex.step(0.02)  # wall time passes, simulated time does not
        assert not node.done
        step = 0
        while not node.done:
            step += 1
            sim.publish(ipc.ClockTick(time=step * 0.25, step=step))
            ex.run_until(lambda s=step: clock.step >= s or node.done, timeout=5)
            ex.step(0)  # what the tick made due
        print("steps", step, "slept", node.result)
        assert step == 4 and node.result == pytest.approx(1.0)


@command
def ask(ctx, n: int):
    reply = yield ctx.query(Ping(n), to="responder", timeout=2.0)
    return reply.n


def test_a_command_waits_on_a_bus_query_without_blocking_the_agenda(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("responder", address) as resp, ipc.Module("exec", address) as bus:
        late: list[ipc.Envelope] = []
        resp.subscribe(Ping, lambda m, e: late.append(e))  # answers later, from outside
        ex = Executive(bus)
        asking = ex.spawn(ask(21))
        other = ex.spawn(nap(0.05))
        assert wait_until(lambda: late != [], step=lambda: (resp.listen(0.01), ex.step(0.01)))
        ex.run_until(lambda: other.done, timeout=5)  # ran while the query waited
        assert not asking.done
        resp.respond(late[0], Pong(42))
        ex.run_until(lambda: asking.done, timeout=5)
        assert asking.achieved and asking.result == 42


def test_a_failed_query_fails_the_command(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("exec", address) as bus:
        with pytest.raises(UnhandledFailure) as info:
            Executive(bus).run(ask(1), timeout=5)
        exc = info.value.exception
        assert isinstance(exc, TaskError) and "is not connected" in exc.error


@goal
def two(ctx):
    ctx.spawn(nap(0.01), label="a")
    ctx.spawn(nap(0.01), label="b", serial=PREVIOUS)


def test_life_cycle_events_are_published_on_the_bus(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("viewer", address) as viewer, ipc.Module("exec", address) as bus:
        seen: list[NodeEvent] = []
        viewer.subscribe(NodeEvent, lambda e, env: seen.append(e))
        viewer.listen(0.05)
        ex = Executive(bus, publish_events=True)
        ex.run(two(), timeout=5)
        assert wait_until(
            lambda: any(
                e.task.endswith("two") and e.interval == "execution" and e.point == "completed"
                for e in seen
            ),
            step=lambda: viewer.listen(0.02),
        )
    a = [e for e in seen if e.label == "a"]
    assert [(e.interval, e.point) for e in a][-1] == ("execution", "completed")
    assert all(e.agent == "exec" and e.parent == 1 for e in a)
    assert len(seen) == 3 * 9  # three nodes, nine events each


def test_text_dump_and_dot() -> None:
    ex = Executive()
    ex.run(two())
    text = ex.dump()
    print(text)
    assert text.splitlines()[0].startswith("goal two#1: achieved")
    assert "  command nap#2 [a]: achieved (handled expanded achieved alive)" in text
    dot = ex.to_dot()
    assert dot.startswith("digraph tasks {") and "n1 -> n2;" in dot and "n1 -> n3;" in dot
    assert "palegreen" in dot
