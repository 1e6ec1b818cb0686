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


@command
def ask_directly(ctx, n: int, to: str | None = "responder"):
    reply = yield ctx.query(Ping(n), to=to, timeout=2.0, direct=True)
    return reply.n


def test_a_command_asks_directly_and_a_refused_route_fails_it(central_thread) -> None:
    """ctx.query(direct=True): the query goes to the responder's own socket (central counts
    none of it); a query central says nobody handles fails the command as a routed one."""
    import threading

    central, address = central_thread
    resp = ipc.Module("responder", address)
    resp.subscribe(Ping, lambda m, e: Pong(m.n * 3))
    resp.offer_direct()
    done = threading.Event()
    thread = threading.Thread(target=lambda: resp.dispatch(until=done.is_set))
    thread.start()
    try:
        with ipc.Module("exec", address) as bus:
            ex = Executive(bus)
            node = ex.spawn(ask_directly(7))
            ex.run_until(lambda: node.done, timeout=5)
            with pytest.raises(UnhandledFailure) as info:
                ex.run(ask_directly(1, to="nobody"), timeout=5)
            counted = central.counts_table()["exec"]["accepted"]
    finally:
        done.set()
        thread.join(5)
        resp.close()
    assert node.achieved and node.result == 21
    assert counted == 0  # neither query passed central
    exc = info.value.exception
    assert isinstance(exc, TaskError) and "'nobody' is not connected" in exc.error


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
