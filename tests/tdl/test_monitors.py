"""Monitors: period, maximum activations and triggers, activate at / in; activations as nodes."""

from __future__ import annotations

import itertools
import time

from tdl import Executive, achieved, command, goal, monitor
from tests.tdl.helpers import Trace

SEEN: list[tuple[int, float]] = []


@monitor(period=0.03, max_activations=4)
def poll(ctx):
    SEEN.append((ctx.activation, time.monotonic()))


@monitor(period=0.02)
def until_three(ctx):
    SEEN.append((ctx.activation, time.monotonic()))
    if ctx.activation >= 3:
        ctx.trigger()


def test_max_activations_and_period() -> None:
    SEEN.clear()
    ex = Executive()
    root = ex.run(poll())
    print(ex.dump())
    assert [a for a, _ in SEEN] == [1, 2, 3, 4]
    gaps = [b - a for (_, a), (_, b) in itertools.pairwise(SEEN)]
    assert all(g >= 0.025 for g in gaps)
    assert root.achieved and len(root.children) == 4
    assert [c.label for c in root.children] == [f"activation[{i}]" for i in range(1, 5)]


def test_max_triggers_given_at_spawn_overrides() -> None:
    SEEN.clear()
    ex = Executive()
    root = ex.run(until_three(), max_triggers=1)
    assert [a for a, _ in SEEN] == [1, 2, 3] and root.triggers == 1 and root.achieved


@command
def wait_a_bit(ctx, s: float):
    yield ctx.sleep(s)


@goal
def guarded(ctx):
    ctx.spawn(wait_a_bit(0.1), label="work")
    ctx.spawn(
        until_three(), label="watch", terminate_at=achieved("work"), period=0.5, activate_in=0.02
    )


def test_activate_in_and_terminate_at_for_a_monitor() -> None:
    SEEN.clear()
    ex = Executive()
    tr = Trace(ex)
    t0 = time.monotonic()
    root = ex.run(guarded())
    assert len(SEEN) == 1 and SEEN[0][1] - t0 >= 0.02
    assert root.children[1].terminated
    assert tr.before(("work", "execution", "completed"), ("watch", "termination", "completed"))


@goal
def activate_at(ctx):
    ctx.spawn(wait_a_bit(0.05), label="work")
    ctx.spawn(poll(), label="watch", activate_at=achieved("work"), max_activations=1)


def test_activate_at_an_event() -> None:
    SEEN.clear()
    ex = Executive()
    tr = Trace(ex)
    ex.run(activate_at())
    assert len(SEEN) == 1
    assert tr.before(("work", "execution", "completed"), ("watch", "execution", "active"))
