"""What TDL can say that we could not before (issue #15, part 2), each from TDL's manual."""

from __future__ import annotations

import pytest

from tdl import (
    ConstraintError,
    Executive,
    TaskException,
    command,
    goal,
    handler,
    monitor,
)
from tests.tdl.helpers import Trace

LOG: list[str] = []


@command
def note(ctx, text: str):
    LOG.append(text)


@command
def wait(ctx, seconds: float):
    yield ctx.sleep(seconds)


class Jammed(TaskException):
    pass


@handler(Jammed)
def unjam(ctx):
    LOG.append("unjammed (declared)")


@handler(Jammed)
def unjam_here(ctx):
    LOG.append("unjammed (at the spawn)")


@command(handlers=[unjam()], on_terminate=note("stopped (declared)"))
def jams(ctx, seconds: float = 0.0):
    """TDL: ``Command jams() ... exception handler unjam(); on terminate ...`` in the
    task's own definition."""
    if seconds:
        yield ctx.sleep(seconds)
    raise Jammed()


@goal
def spawns_jams(ctx, at_spawn: bool):
    ctx.spawn(jams(), handlers=[unjam_here()] if at_spawn else [])


def test_handlers_declared_with_the_definition_apply_to_every_spawn() -> None:
    LOG.clear()
    Executive().run(spawns_jams(False))
    assert LOG == ["unjammed (declared)"]
    LOG.clear()
    Executive().run(spawns_jams(True))  # the spawn's own is attached later: tried first
    assert LOG == ["unjammed (at the spawn)"]


@goal
def terminates_jams(ctx):
    t = ctx.spawn(jams(5.0), label="t")
    yield ctx.sleep(0.02)
    ctx.terminate(t)


def test_on_terminate_declared_with_the_definition() -> None:
    LOG.clear()
    Executive().run(terminates_jams())
    assert LOG == ["stopped (declared)"]


@goal
def several_on_terminate(ctx):
    """TDL allows several ON TERMINATE clauses, each a task with its own constraints."""
    t = ctx.spawn(
        wait(5.0),
        label="t",
        on_terminate=[
            note("first"),
            (wait(0.05), {"label": "slow-cleanup"}),
            (note("after the slow one"), {"label": "last", "serial": "slow-cleanup"}),
        ],
    )
    yield ctx.sleep(0.02)
    ctx.terminate(t)


def test_several_on_terminate_tasks_with_their_own_labels_and_constraints() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(several_on_terminate())
    assert LOG == ["first", "after the slow one"]
    assert tr.before(("slow-cleanup", "execution", "completed"), ("last", "handling", "active"))
    assert {c.label for c in root.children} >= {"t", "slow-cleanup", "last"}
    with pytest.raises(ConstraintError, match="on_terminate: expected task calls"):
        ex.spawn(wait(1.0), on_terminate=[("not a call", {})])


@monitor(period=0.01, max_activations=4)
def counting(ctx):
    """Reads its own parameters, and a persistent variable across its activations."""
    seen = ctx.persistent.setdefault("seen", [])
    seen.append((ctx.activation, ctx.activations, ctx.triggers))
    if ctx.activation % 2 == 0:
        ctx.trigger()
    LOG.append(f"{ctx.monitor_options}")


@goal
def runs_counting(ctx):
    ctx.spawn(counting(), label="m", max_triggers=5)


def test_a_monitor_reads_its_parameters_and_keeps_persistent_variables() -> None:
    LOG.clear()
    root = Executive().run(runs_counting())
    m = root.children[0]
    assert m.persistent == {"seen": [(1, 1, 0), (2, 2, 0), (3, 3, 1), (4, 4, 1)]}
    assert LOG[0] == "{'period': 0.01, 'max_activations': 4, 'max_triggers': 5}"
    assert m.triggers == 2 and m.achieved
