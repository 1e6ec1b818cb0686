"""Exceptions: handler search up the ancestors, most recent first, by name or base,
only while activations remain; bypass; retry; unhandled failures reported with the chain."""

from __future__ import annotations

import pytest

from tdl import (
    PREVIOUS,
    Executive,
    TaskError,
    TaskException,
    UnhandledFailure,
    command,
    goal,
    handler,
    retry,
)
from tests.tdl.helpers import Trace


class MoveFailure(TaskException):
    distance_left: float


class Blocked(MoveFailure):
    by: str = "?"


class Other(TaskException):
    pass


LOG: list[str] = []


@command
def fails(ctx, exc: TaskException):
    LOG.append("fails")
    raise exc


@command
def ok(ctx, name: str):
    LOG.append(name)
    return name


@handler(MoveFailure)
def on_move(ctx, tag: str):
    LOG.append(f"{tag}:{type(ctx.exception).__name__}:{ctx.exception.distance_left}")


@handler(Blocked)
def on_blocked(ctx, tag: str):
    LOG.append(f"{tag}:blocked by {ctx.exception.by}")


@handler(Other, MoveFailure)
def passes_on(ctx, tag: str):
    LOG.append(f"{tag}:bypass")
    ctx.bypass()


@goal
def middle(ctx, exc: TaskException):
    ctx.spawn(fails(exc), label="f")


@goal
def outer(ctx, exc: TaskException):
    ctx.spawn(middle(exc), label="m", handlers=[on_move("inner")])
    ctx.spawn(ok("after"), serial=PREVIOUS)


def test_nearest_ancestor_handles_first_and_subclass_matches_base() -> None:
    LOG.clear()
    ex = Executive()
    root = ex.run(outer(Blocked(0.5, by="rib")), handlers=[on_move("outer")])
    print(LOG, ex.dump())
    assert LOG == ["fails", "inner:Blocked:0.5", "after"]
    assert root.achieved
    failed = root.children[0].children[0]
    assert failed.failed and isinstance(failed.exception, Blocked)
    handler_node = root.children[0].children[1]
    assert handler_node.short_name == "on_move" and handler_node.achieved


@goal
def attached_twice(ctx):
    ctx.add_handler(on_move("first-attached"))
    ctx.add_handler(on_blocked("last-attached"))
    ctx.spawn(fails(Blocked(1.0, by="spar")))


def test_most_recently_attached_is_tried_first() -> None:
    LOG.clear()
    Executive().run(attached_twice())
    assert LOG == ["fails", "last-attached:blocked by spar"]


def test_no_match_goes_up_and_unhandled_is_reported_with_the_chain() -> None:
    LOG.clear()
    ex = Executive()
    with pytest.raises(UnhandledFailure) as info:
        ex.run(outer(Other()))
    print(info.value)
    assert info.value.chain == ["outer", "middle[m]", "fails[f]"]
    assert isinstance(info.value.exception, Other)
    assert "after" not in LOG  # the tree was stopped
    assert ex.failures and ex.failures[0].node.short_name == "fails"


@goal
def bypassing(ctx):
    ctx.spawn(middle(MoveFailure(2.0)), handlers=[passes_on("inner")])


def test_bypass_passes_to_the_next_handler_up() -> None:
    LOG.clear()
    Executive().run(bypassing(), handlers=[on_move("outer")])
    assert LOG == ["fails", "inner:bypass", "outer:MoveFailure:2.0"]


ATTEMPTS: list[int] = []


@command
def flaky(ctx, succeed_on: int):
    ATTEMPTS.append(len(ATTEMPTS) + 1)
    if len(ATTEMPTS) < succeed_on:
        raise MoveFailure(float(succeed_on - len(ATTEMPTS)))
    return "done"


@goal
def with_retry(ctx, succeed_on: int, times: int):
    ctx.spawn(flaky(succeed_on), label="flaky", handlers=[retry(times)])
    ctx.spawn(ok("after-flaky"), label="after-flaky", serial="flaky")


def test_retry_until_success_keeps_dependents_waiting() -> None:
    ATTEMPTS.clear()
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(with_retry(3, 5))
    print(ex.dump())
    assert ATTEMPTS == [1, 2, 3] and root.achieved
    assert LOG == ["after-flaky"]
    flakies = [c for c in root.children if c.short_name == "flaky"]
    assert [c.status for c in flakies] == ["failed", "failed", "achieved"]
    # the dependent waited for the replacement that succeeded
    assert tr.index("after-flaky", "handling", "active") > max(
        i for i, e in enumerate(tr.events) if e[0] == "flaky" and e[2] == "completed"
    )


def test_retry_gives_up_when_its_activations_are_used() -> None:
    ATTEMPTS.clear()
    with pytest.raises(UnhandledFailure) as info:
        Executive().run(with_retry(10, 2))
    assert ATTEMPTS == [1, 2, 3]  # the first try and two retries
    assert isinstance(info.value.exception, MoveFailure)


@handler(MoveFailure, max_activations=1)
def once(ctx):
    LOG.append("once")


@goal
def two_failures(ctx):
    ctx.add_handler(once())
    ctx.spawn(fails(MoveFailure(1.0)))
    ctx.spawn(fails(MoveFailure(2.0)), serial=PREVIOUS)


def test_a_handler_is_tried_only_while_it_has_activations() -> None:
    LOG.clear()
    with pytest.raises(UnhandledFailure):
        Executive().run(two_failures())
    assert LOG.count("once") == 1


@command
def buggy(ctx):
    return 1 / 0


def test_a_python_error_in_a_body_is_a_task_error() -> None:
    with pytest.raises(UnhandledFailure) as info:
        Executive().run(buggy())
    exc = info.value.exception
    assert isinstance(exc, TaskError) and exc.kind == "ZeroDivisionError"
    assert "division by zero" in exc.error


def test_task_exception_fields() -> None:
    e = Blocked(0.25, by="post")
    assert e.data == {"distance_left": 0.25, "by": "post"} and Blocked.fields == (
        "distance_left",
        "by",
    )
    assert Blocked(0.1).by == "?"
    with pytest.raises(TypeError, match="missing field 'distance_left'"):
        Blocked()
    with pytest.raises(TypeError, match="has no field 'speed'"):
        Blocked(1.0, speed=2)


@handler(MoveFailure)
def slow_recovery(ctx):
    yield ok("recovering")
    yield ctx.sleep(0.1)
    LOG.append("recovered")


@goal
def inner_goal(ctx):
    ctx.spawn(fails(MoveFailure(0.3)), label="f")


@goal
def holder(ctx):
    yield ctx.spawn(inner_goal(), label="inner")
    LOG.append("holder moves on")


def test_ancestors_wait_for_the_handler_before_completing() -> None:
    # The failing task's own parent (inner) would otherwise be finished at once: its only
    # child failed. It must not let 'holder' move on before the handler has recovered.
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(holder(), handlers=[slow_recovery()])
    print(LOG)
    assert LOG == ["fails", "recovering", "recovered", "holder moves on"]
    assert tr.before(
        ("slow_recovery", "execution", "completed"), ("inner", "execution", "completed")
    )
    assert root.achieved
