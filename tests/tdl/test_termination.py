"""Termination of subtrees, suspension, postponed commands and waiting forms."""

from __future__ import annotations

import time

import pytest

from tdl import ConstraintError, Executive, TdlError, command, goal
from tests.tdl.helpers import Trace

LOG: list[str] = []


@command
def pause(ctx, seconds: float, name: str = ""):
    yield ctx.sleep(seconds)
    LOG.append(name)


@goal
def subtree(ctx):
    ctx.spawn(pause(5, "a"), label="a")
    ctx.spawn(pause(5, "b"), label="b")


@goal
def terminator(ctx):
    ctx.spawn(subtree(), label="sub")
    ctx.spawn(pause(0.05, "t"), label="t")
    yield ctx.sleep(0.1)
    ctx.terminate("sub")


def test_terminating_a_task_terminates_its_subtree() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    t0 = time.monotonic()
    root = ex.run(terminator())
    assert time.monotonic() - t0 < 4
    sub = root.children[0]
    assert sub.terminated and all(c.terminated for c in sub.children)
    assert LOG == ["t"]
    for c in ("a", "b"):
        assert tr.before((c, "termination", "completed"), ("sub", "termination", "completed"))
    assert root.achieved


def test_suspend_holds_handling_until_unsuspend() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    node = ex.spawn(subtree())
    ex.suspend(node)
    for _ in range(5):
        ex.step(0.01)
    assert not tr.has("subtree", "handling", "active") and node.status == "suspended"
    ex.unsuspend(node)
    ex.terminate(node)
    assert node.terminated
    assert tr.has("subtree", "handling", "active")


@goal
def holds_children(ctx):
    ctx.spawn(pause(0.01, "held"), label="held", disable_for=0.05)
    yield ctx.sleep(0.3)


def test_suspending_a_running_goal_holds_its_children_not_yet_started() -> None:
    LOG.clear()
    ex = Executive()
    node = ex.spawn(holds_children())
    ex.step(0)  # the goal expands: its child is spawned, held 0.05 s
    ex.suspend(node)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.1:
        ex.step(0.01)
    assert LOG == []
    ex.unsuspend(node)
    ex.run_until(lambda: node.done, timeout=5)
    assert LOG == ["held"] and node.achieved


CONT = []


@command
def postponed(ctx):
    CONT.append(ctx.postpone())  # returns without completing


def test_postponed_command_completes_on_resume() -> None:
    CONT.clear()
    ex = Executive()
    node = ex.spawn(postponed())
    ex.step(0)
    assert node.status == "achieving" and len(CONT) == 1
    CONT[0].complete("resumed")
    assert node.achieved and node.result == "resumed"
    with pytest.raises(TdlError, match="already used"):
        CONT[0].complete()


@goal
def waits_on_all(ctx):
    a = ctx.spawn(pause(0.02, "x"), wait=True)
    results = yield ctx.spawn(pause(0.01, "y"))
    LOG.append(f"after both: {a.achieved}")
    return results


def test_wait_constraint_pauses_the_generator_body() -> None:
    LOG.clear()
    Executive().run(waits_on_all())
    assert LOG == ["y", "x", "after both: True"]


@goal
def wait_in_plain_body(ctx):
    ctx.spawn(pause(0.01), wait=True)


def test_wait_needs_a_generator_body() -> None:
    with pytest.raises(Exception, match="only a generator body can wait"):
        Executive().run(wait_in_plain_body())
    assert issubclass(ConstraintError, TdlError)


def test_deadlock_is_reported_with_the_tree() -> None:
    @command
    def never(ctx):
        ctx.postpone()

    with pytest.raises(TdlError, match="nothing left to do") as info:
        Executive().run(never())
    assert "achieving" in str(info.value)


def test_spawning_a_task_definition_instead_of_a_call() -> None:
    with pytest.raises(TdlError, match="forget the parentheses"):
        Executive().spawn(pause)
