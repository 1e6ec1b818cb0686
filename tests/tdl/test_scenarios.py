"""The behaviours of the original TDL tests (tdl-reference.md), asserted on the order of events."""

from __future__ import annotations

import time

from tdl import PREVIOUS, Executive, achieved, command, goal
from tests.tdl.helpers import Trace

LOG: list[str] = []


@command
def leaf(ctx, name: str):
    LOG.append(name)


@goal
def sub(ctx, name: str):
    LOG.append(f"expand {name}")
    ctx.spawn(leaf(f"{name}.1"), label=f"{name}.1")


@goal
def scenario1(ctx):
    ctx.spawn(sub("B"), label="B")
    ctx.spawn(sub("C"), label="C", serial=PREVIOUS)
    ctx.spawn(sub("D"), label="D", sequential_achievement=PREVIOUS)


def test_serial_then_sequential_achievement() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    ex.run(scenario1())
    print(LOG)
    # C expands only after B's whole subtree is achieved
    assert tr.before(("B.1", "execution", "completed"), ("C", "expansion", "active"))
    assert tr.before(("B", "execution", "completed"), ("C", "handling", "active"))
    # D's expansion may go ahead (it is not held back by C), but D executes only after C
    assert tr.before(("D", "expansion", "active"), ("C", "expansion", "active"))
    assert tr.before(("C", "execution", "completed"), ("D", "execution", "active"))
    assert LOG.index("C.1") < LOG.index("D.1")


@goal
def scenario2(ctx):
    ctx.spawn(leaf("C"), label="C")
    ctx.spawn(leaf("F"), label="F", sequential_achievement="C")
    ctx.spawn(leaf("G"), label="G", sequential_achievement="C")
    ctx.spawn(leaf("D"), label="D", sequential_achievement=["F", "G"])


def test_fan_out_and_join() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    ex.run(scenario2())
    assert LOG[0] == "C" and LOG[-1] == "D" and set(LOG[1:3]) == {"F", "G"}
    for x in ("F", "G"):
        assert tr.before(("C", "execution", "completed"), (x, "execution", "active"))
        assert tr.before((x, "execution", "completed"), ("D", "execution", "active"))


@goal
def scenario3(ctx):
    with ctx.constraints(sequential_handling=PREVIOUS):
        with ctx.constraints(sequential_expansion=PREVIOUS, serial=PREVIOUS):
            ctx.spawn(sub("A"), label="A")
            ctx.spawn(sub("B"), label="B")
        ctx.spawn(sub("C"), label="C", sequential_achievement=PREVIOUS)


def test_nested_constraint_blocks() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    ex.run(scenario3())
    print(LOG)
    assert [x for x in LOG if x.startswith("expand")] == ["expand A", "expand B", "expand C"]
    assert tr.before(("A", "execution", "completed"), ("B", "execution", "completed"))
    assert tr.before(("B", "execution", "completed"), ("C", "execution", "completed"))
    assert tr.before(("A", "handling", "completed"), ("B", "handling", "active"))


@goal
def other_after_foo(ctx):
    ctx.spawn(slow_leaf("foo", 0.1), label="foo")
    ctx.spawn(stamp("other"), label="other", disable_for=0.3, disable_after=achieved("foo"))


STAMPS: dict[str, float] = {}


@command
def slow_leaf(ctx, name: str, seconds: float):
    yield ctx.sleep(seconds)
    STAMPS[name] = time.monotonic()


@command
def stamp(ctx, name: str):
    STAMPS[name] = time.monotonic()


def test_disable_handling_for_a_time_after_an_event() -> None:
    STAMPS.clear()
    ex = Executive()
    tr = Trace(ex)
    ex.run(other_after_foo())
    gap = STAMPS["other"] - STAMPS["foo"]
    print(f"other ran {gap:.3f} s after foo completed")
    assert gap >= 0.3
    assert tr.before(("foo", "execution", "completed"), ("other", "handling", "active"))


@goal
def polygon(ctx, sides: int, overlap: bool):
    kw = {"sequential_achievement": PREVIOUS}
    kw["sequential_expansion" if overlap else "serial"] = PREVIOUS
    with ctx.constraints(**kw):
        for i in range(sides):
            ctx.spawn(side(i), label=f"side[{i}]")


@goal
def side(ctx, i: int):
    yield ctx.sleep(0.02)  # planning the side takes time
    ctx.spawn(slow_leaf(f"move{i}", 0.06))  # executing a side takes longer


def test_polygon_overlaps_expansion_with_execution() -> None:
    # With sequential expansion + achievement, the next side expands while the current executes.
    # (So the shape finishes sooner; asserted here on the order of events, not on wall time.)
    for overlap in (False, True):
        ex = Executive()
        tr = Trace(ex)
        ex.run(polygon(4, overlap))
        for i in range(3):
            planned_early = tr.index(f"side[{i + 1}]", "expansion", "completed") < tr.index(
                f"side[{i}]", "execution", "completed"
            )
            assert planned_early == overlap
            # either way, the sides are driven in order
            assert tr.before(
                (f"side[{i}]", "execution", "completed"),
                (f"side[{i + 1}]", "execution", "completed"),
            )
