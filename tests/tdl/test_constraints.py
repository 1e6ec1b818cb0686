"""Each constraint, asserted on the order of events (and on times, as lower bounds)."""

from __future__ import annotations

import time

import pytest

from tdl import (
    CHILD,
    PREVIOUS,
    THIS,
    ConstraintCycle,
    ConstraintError,
    Executive,
    achieved,
    command,
    event,
    expanded,
    goal,
    handled,
    started,
)
from tests.tdl.helpers import Trace

STAMP: dict[str, float] = {}


@command
def mark(ctx, name: str):
    STAMP[name] = time.monotonic()
    return name


@command
def pause(ctx, seconds: float):
    yield ctx.sleep(seconds)


@goal
def pair(ctx, **kw):
    ctx.spawn(pause(0.05), label="first")
    ctx.spawn(mark("second"), label="second", **kw)


def run_pair(**kw) -> Trace:
    ex = Executive()
    tr = Trace(ex)
    ex.run(pair(**kw))
    return tr


def test_parallel_is_the_default() -> None:
    tr = run_pair()
    assert tr.before(("second", "execution", "completed"), ("first", "execution", "completed"))
    tr = run_pair(parallel=True)
    assert tr.before(("second", "execution", "completed"), ("first", "execution", "completed"))


@pytest.mark.parametrize(
    ("kw", "held"),
    [
        ({"serial": PREVIOUS}, "handling"),
        ({"serial": "first"}, "handling"),
        ({"sequential_execution": "first"}, "execution"),
        ({"sequential_achievement": PREVIOUS}, "execution"),
    ],
)
def test_waiting_for_achievement(kw: dict, held: str) -> None:
    tr = run_pair(**kw)
    assert tr.before(("first", "execution", "completed"), ("second", held, "active"))


def test_sequential_handling_and_expansion() -> None:
    tr = run_pair(sequential_handling=PREVIOUS)
    assert tr.before(("first", "handling", "completed"), ("second", "handling", "active"))
    tr = run_pair(sequential_expansion=PREVIOUS)
    assert tr.before(("first", "expansion", "completed"), ("second", "expansion", "active"))


def test_disable_until_an_event_for_each_interval() -> None:
    for interval in ("handling", "expansion", "execution"):
        tr = run_pair(disable_until=achieved("first"), disable_interval=interval)
        assert tr.before(("first", "execution", "completed"), ("second", interval, "active"))
        if interval != "handling":
            assert tr.before(
                ("second", "handling", "completed"), ("first", "execution", "completed")
            )


def test_disable_until_a_time_and_for_a_duration() -> None:
    t0 = time.monotonic()
    ex = Executive()
    ex.run(pair(disable_until=ex.now() + 0.15))
    assert STAMP["second"] - t0 >= 0.15
    t0 = time.monotonic()
    run_pair(disable_for=0.1)
    assert STAMP["second"] - t0 >= 0.1


def test_event_points_enabled_active_completed() -> None:
    tr = run_pair(disable_until=started("first"))
    assert tr.before(("first", "execution", "active"), ("second", "handling", "active"))
    tr = run_pair(disable_until=event("first", "handling", "enabled"))
    assert tr.before(("first", "handling", "enabled"), ("second", "handling", "active"))
    tr = run_pair(disable_until=handled("first"), disable_interval="execution")
    assert tr.before(("first", "handling", "completed"), ("second", "execution", "active"))
    tr = run_pair(disable_until=expanded("first"), disable_interval="planning")
    assert tr.before(("first", "expansion", "completed"), ("second", "expansion", "active"))


@goal
def terminated_pair(ctx, **kw):
    ctx.spawn(pause(0.05), label="first")
    ctx.spawn(pause(5.0), label="long", **kw)


def test_terminate_at_an_event_and_at_a_time() -> None:
    ex = Executive()
    tr = Trace(ex)
    t0 = time.monotonic()
    root = ex.run(terminated_pair(terminate_at=achieved("first")))
    assert time.monotonic() - t0 < 4.0  # it did not run its 5 s
    assert tr.before(("first", "execution", "completed"), ("long", "termination", "completed"))
    assert root.achieved and root.children[1].terminated
    ex = Executive()
    t0 = time.monotonic()
    root = ex.run(terminated_pair(terminate_at=ex.now() + 0.1))
    assert 0.1 <= time.monotonic() - t0 < 4.0 and root.children[1].terminated


def test_terminate_in_and_terminate_in_after() -> None:
    ex = Executive()
    tr = Trace(ex)
    t0 = time.monotonic()
    root = ex.run(terminated_pair(terminate_in=0.1))
    assert 0.1 <= time.monotonic() - t0 < 4.0 and root.children[1].terminated
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(terminated_pair(terminate_in=0.05, terminate_after=achieved("first")))
    assert tr.before(("first", "execution", "completed"), ("long", "termination", "active"))
    assert root.children[1].terminated


@goal
def deep(ctx):
    yield ctx.sleep(0.05)
    ctx.spawn(mark("deep-leaf"), label="deep-leaf")


@goal
def expand_first_pair(ctx, flag: bool):
    ctx.spawn(deep(), label="g", expand_first=flag or None)


def test_expand_first_holds_execution_until_the_subtree_is_expanded() -> None:
    ex = Executive()
    tr = Trace(ex)
    ex.run(expand_first_pair(True))
    assert tr.before(("g", "expansion", "completed"), ("g", "execution", "active"))
    ex = Executive()
    tr = Trace(ex)
    ex.run(expand_first_pair(False))
    assert tr.before(("g", "execution", "active"), ("g", "expansion", "completed"))


@goal
def delayed(ctx):
    ctx.spawn(pause(0.05), label="first")
    ctx.spawn(deep(), label="g", delay_expansion=True, sequential_execution="first")


def test_delay_expansion_waits_until_execution_is_enabled() -> None:
    ex = Executive()
    tr = Trace(ex)
    ex.run(delayed())
    assert tr.before(("first", "execution", "completed"), ("g", "expansion", "active"))
    assert tr.before(("g", "execution", "enabled"), ("g", "expansion", "active"))


@goal
def with_cleanup(ctx):
    ctx.spawn(pause(5), label="long", on_terminate=mark("cleanup"), terminate_in=0.05)


def test_on_terminate_spawns_its_task() -> None:
    STAMP.pop("cleanup", None)
    ex = Executive()
    root = ex.run(with_cleanup())
    assert "cleanup" in STAMP
    assert [c.short_name for c in root.children] == ["pause", "mark"]


@goal
def tags(ctx):
    a = ctx.spawn(pause(0.03), label="a")
    ctx.spawn(mark("after-a"), label="b", serial=a)  # a node itself is a ref
    ctx.spawn(pause(5), label="self-limited", terminate_in=0.05, terminate_after=started(CHILD))
    ctx.spawn(mark("after-this"), label="c", disable_until=started(THIS))


def test_nodes_and_tags_as_refs() -> None:
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(tags())
    assert tr.before(("a", "execution", "completed"), ("b", "handling", "active"))
    assert root.children[2].terminated


@goal
def labelled_loop(ctx):
    for i in range(3):
        ctx.spawn(pause(0.01 * (3 - i)), label=f"step[{i}]")
    ctx.spawn(mark("last"), label="last", serial=[f"step[{i}]" for i in range(3)])


def test_indexed_labels_and_lists_of_refs() -> None:
    ex = Executive()
    tr = Trace(ex)
    ex.run(labelled_loop())
    for i in range(3):
        assert tr.before((f"step[{i}]", "execution", "completed"), ("last", "handling", "active"))


@goal
def standalone(ctx):
    a = ctx.spawn(mark("x"), label="x", disable_for=0.02)
    ctx.spawn(pause(0.05), label="p")
    ctx.constrain(a, serial="p")  # TDL's stand-alone "x serial p;"


def test_standalone_constraint_statement() -> None:
    ex = Executive()
    tr = Trace(ex)
    ex.run(standalone())
    assert tr.before(("p", "execution", "completed"), ("x", "handling", "active"))


@goal
def bad_label(ctx):
    ctx.spawn(mark("y"), serial="nowhere")


@goal
def cyclic(ctx):
    a = ctx.spawn(pause(0.01), label="a")
    b = ctx.spawn(pause(0.01), label="b", serial=a)
    ctx.constrain(a, serial=b)


@goal
def self_wait(ctx):
    ctx.spawn(pause(0.01), serial=CHILD)


def test_bad_constraints_fail_the_spawning_task_with_a_clear_error() -> None:
    for body, text in (
        (bad_label, "serial: no task labelled 'nowhere'"),  # strict: TDL's default is a no-op
        (cyclic, "would wait on pause, which already waits on it"),
        (self_wait, "cannot wait on itself"),
    ):
        ex = Executive(strict=True)
        with pytest.raises(Exception) as info:
            ex.run(body())
        print(info.value)
        assert text in str(info.value)
        assert "ConstraintCycle" in str(info.value) or "ConstraintError" in str(info.value)


def test_malformed_constraint_keywords_are_refused_at_the_call() -> None:
    ex = Executive()
    with pytest.raises(ConstraintError, match="unknown constraint 'seriall'"):
        ex.spawn(mark("z"), seriall=PREVIOUS)
    with pytest.raises(ConstraintError, match="terminate_in: expected seconds >= 0"):
        ex.spawn(mark("z"), terminate_in=-1)
    with pytest.raises(ConstraintError, match="disable_after: needs disable_for"):
        ex.spawn(mark("z"), disable_after=achieved("x"))
    with pytest.raises(ConstraintError, match="unknown interval 'acting'"):
        ex.spawn(mark("z"), disable_interval="acting")
    assert issubclass(ConstraintCycle, ConstraintError)
