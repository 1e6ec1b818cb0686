"""Distributed TDL across real processes: spawn on another agent, wait, constraints,
termination, suspension, exceptions handled on the spawning side, unreachable agents."""

from __future__ import annotations

import signal
import time

import pytest

import ipc
from tdl import (
    AgentUnavailable,
    Executive,
    TaskError,
    UnhandledFailure,
    achieved,
    command,
    goal,
    handler,
)
from tdl.messages import NodeEvent
from tests.ipc.msgs import Pong
from tests.tdl.helpers import Trace
from tests.tdl.remote_tasks import (
    GripLost,
    answer_with_a_message,
    foo,
    long_remote,
    remote_fail,
    remote_goal,
)

SERVER = "ServerAgent"


@pytest.fixture
def server(central_proc, procs):
    p = procs.start("tests/tdl/agent.py", SERVER, env={"SYNDICATE_CENTRAL": central_proc})
    assert p.stdout.readline().strip() == "ready", p.stderr.read()
    return p


@pytest.fixture
def client(central_proc, server):
    bus = ipc.Module("ClientAgent", central_proc)
    remote_events: list[tuple[str, str, str, str]] = []
    bus.subscribe(
        NodeEvent,
        lambda e, env: remote_events.append(
            (e.agent, e.task.rsplit(".", 1)[-1], e.interval, e.point)
        ),
    )
    ex = Executive(bus, agent_timeout=0.5)
    ex.remote_events = remote_events
    try:
        yield ex
    finally:
        bus.close()


@goal
def client_goal(ctx):
    result = yield ctx.spawn(foo(0.1), on=SERVER, label="foo")
    return result


def test_a_goal_spawned_on_another_agent_runs_there_and_the_spawner_waits(client) -> None:
    tr = Trace(client)
    root = client.run(client_goal(), timeout=10)
    print(client.dump())
    assert root.achieved and root.result == "foo done on ServerAgent"
    stand_in = root.children[0]
    assert stand_in.remote is not None and stand_in.achieved
    assert tr.before(("foo", "execution", "completed"), ("client_goal", "execution", "completed"))
    # it really executed over there
    assert (SERVER, "foo", "execution", "completed") in client.remote_events


STAMPS: dict[str, float] = {}


@command
def other_task(ctx):
    STAMPS["other"] = time.monotonic()


@goal
def disable_after_remote(ctx):
    f = ctx.spawn(foo(0.1), on=SERVER, label="foo")
    ctx.spawn(other_task(), label="other", disable_for=1.0, disable_after=achieved(f))


def test_disable_handling_for_one_second_after_a_remote_task_completes(client) -> None:
    tr = Trace(client)
    done_at: list[float] = []
    client.on_event(
        lambda n, i, p: (
            done_at.append(time.monotonic())
            if (n.label, i, p) == ("foo", "execution", "completed")
            else None
        )
    )
    client.run(disable_after_remote(), timeout=10)
    gap = STAMPS["other"] - done_at[0]
    print(f"other ran {gap:.3f} s after the remote foo was achieved")
    assert gap >= 1.0
    assert tr.before(("foo", "execution", "completed"), ("other", "handling", "active"))


@goal
def chain_across(ctx):
    ctx.spawn(remote_goal(3), on=SERVER, label="remote")
    ctx.spawn(other_task(), label="local", serial="remote")


def test_constraints_hold_across_agents(client) -> None:
    tr = Trace(client)
    root = client.run(chain_across(), timeout=10)
    assert root.achieved
    assert tr.before(("remote", "execution", "completed"), ("local", "handling", "active"))
    steps = [
        e for e in client.remote_events if e[1] == "foo" and e[2:] == ("execution", "completed")
    ]
    assert len(steps) == 3


@goal
def terminate_remote(ctx):
    ctx.spawn(long_remote(), on=SERVER, label="long", terminate_in=0.3)


def test_termination_reaches_the_remote_task(client) -> None:
    t0 = time.monotonic()
    root = client.run(terminate_remote(), timeout=10)
    assert time.monotonic() - t0 < 10
    assert root.achieved and root.children[0].terminated
    deadline = time.monotonic() + 3
    while (SERVER, "long_remote", "termination", "completed") not in client.remote_events:
        assert time.monotonic() < deadline, client.remote_events
        client.step(0.05)


HANDLED: list[dict] = []


@handler(GripLost)
def regrip(ctx):
    HANDLED.append({"agent": ctx.agent, **ctx.exception.data, "failed": ctx.failed.short_name})


@goal
def fail_remotely(ctx):
    ctx.spawn(remote_fail(7.5), on=SERVER, label="grab", handlers=[regrip()])


def test_a_remote_failure_is_handled_on_the_spawning_side(client) -> None:
    HANDLED.clear()
    root = client.run(fail_remotely(), timeout=10)
    print(client.dump())
    assert HANDLED == [
        {"agent": "ClientAgent", "force": 7.5, "part": "rib", "failed": "remote_fail"}
    ]
    assert root.achieved and root.children[0].failed


def test_an_unhandled_remote_failure_reaches_the_spawning_root(client) -> None:
    with pytest.raises(UnhandledFailure) as info:
        client.run(remote_fail(1.0), on=SERVER, timeout=10)
    assert isinstance(info.value.exception, GripLost) and info.value.exception.force == 1.0


def test_suspension_holds_a_remote_task(client) -> None:
    node = client.spawn(foo(0.05), on=SERVER, label="held")
    client.suspend(node)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:
        client.step(0.05)
    assert not any(e[1] == "foo" and e[2:] == ("execution", "active") for e in client.remote_events)
    client.unsuspend(node)
    client.run_until(lambda: node.done, timeout=10)
    assert node.achieved and node.result == "foo done on ServerAgent"


def test_spawning_on_an_agent_that_is_not_connected_fails_after_the_timeout(client) -> None:
    t0 = time.monotonic()
    with pytest.raises(UnhandledFailure) as info:
        client.run(foo(0.1), on="NoSuchAgent", timeout=10)
    waited = time.monotonic() - t0
    assert isinstance(info.value.exception, AgentUnavailable)
    assert info.value.exception.agent == "NoSuchAgent"
    assert waited >= 0.5  # the documented agent timeout, as configured


def test_an_unknown_task_on_the_remote_agent(client) -> None:
    @command(name="only.defined.here")
    def local_only(ctx):
        return 1

    with pytest.raises(UnhandledFailure) as info:
        client.run(local_only(), on=SERVER, timeout=10)
    exc = info.value.exception
    assert isinstance(exc, TaskError) and "unknown task 'only.defined.here'" in exc.error


def test_a_remote_agent_that_dies_fails_its_tasks(client, server) -> None:
    node = client.spawn(long_remote(), on=SERVER)
    client.run_until(lambda: node.state[2] == 2, timeout=10)  # executing over there
    killed = time.monotonic()
    server.send_signal(signal.SIGKILL)
    client.run_until(lambda: node.done, timeout=10)
    print(f"failed {time.monotonic() - killed:.2f} s after the kill")
    assert node.failed and isinstance(node.exception, AgentUnavailable)
    assert client.failures[-1].node is node


@goal
def asks_for_a_message(ctx):
    return (yield ctx.spawn(answer_with_a_message(7), on=SERVER))


def test_a_remote_result_that_is_a_bus_message_comes_back_as_one(client) -> None:
    # It used to be lost: "can not serialize 'Pong' ...; sending None".
    root = client.run(asks_for_a_message(), timeout=10)
    assert root.result == {"reply": Pong(7), "all": [Pong(7), Pong(8)]}
    assert type(root.result["reply"]) is Pong
