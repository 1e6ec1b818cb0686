"""What TDL can say that we could not before (issue #15, part 2), each from TDL's manual."""

from __future__ import annotations

import pytest

from tdl import (
    ConstraintError,
    Executive,
    TaskException,
    achieved,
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


@command
def step(ctx, i: int):
    yield ctx.sleep(0.01 * (3 - i))  # the later iterations finish first
    LOG.append(f"step {i}")


@goal
def iterations_then_one(ctx, ref):
    """TDL: ``for i ... spawn step(i) with label f2[i];`` then ``spawn note() with serial
    f2[.]``: the wildcard names every iteration."""
    for i in range(3):
        ctx.spawn(step(i), label=f"f2[{i}]")
    ctx.spawn(note("after all"), label="after", serial=ref)


def test_a_wildcard_iteration_reference_names_every_iteration() -> None:
    LOG.clear()
    Executive().run(iterations_then_one("f2[.]"))
    assert LOG == ["step 2", "step 1", "step 0", "after all"]
    LOG.clear()
    Executive().run(iterations_then_one("f2[2]"))  # one iteration: the others come later
    assert LOG.index("after all") == 1


@goal
def by_name(ctx):
    """TDL refers to a task by its name: ``spawn note() with serial wait;``."""
    ctx.spawn(wait(0.05))
    ctx.spawn(note("after wait"), serial="wait")
    ctx.spawn(wait(0.02), label="short")
    ctx.spawn(wait(0.08), label="long")
    ctx.spawn(note("after both"), label="both", disable_until=achieved(["short", "long"]))


def test_a_task_is_referred_to_by_its_name_and_groups_wait_for_all() -> None:
    LOG.clear()
    ex = Executive(strict=True)  # every reference resolves
    tr = Trace(ex)
    ex.run(by_name())
    assert LOG == ["after wait", "after both"]
    assert tr.before(("wait", "execution", "completed"), ("note", "handling", "active"))
    assert tr.before(("long", "execution", "completed"), ("both", "handling", "active"))


HANDLES: dict[str, object] = {}


def on_reading(ctx, value: float):
    """The RESUME clause: runs each time the command is resumed, in its context."""
    LOG.append(f"resumed with {value}")
    if value < 1.0:
        HANDLES["meter"] = ctx.postpone(resume=on_reading)  # not yet: postpone again
        return None
    if value > 5.0:
        raise Jammed()
    return value * 10


@command
def read_meter(ctx):
    """TDL: ``POSTPONE;`` with a ``RESUME (value)`` clause, resumed from outside."""
    HANDLES["meter"] = ctx.postpone(resume=on_reading)


@goal
def meter_then_resumes(ctx, values: list[float]):
    m = ctx.spawn(read_meter(), label="meter", handlers=[unjam_here()])
    for v in values:
        yield ctx.sleep(0.01)
        HANDLES["meter"].resume(v)
    yield m
    LOG.append(f"result {m.result}")


def test_postpone_and_resume_with_a_resume_body() -> None:
    LOG.clear()
    Executive().run(meter_then_resumes([0.5, 2.0]))
    assert LOG == ["resumed with 0.5", "resumed with 2.0", "result 20.0"]
    LOG.clear()
    Executive().run(meter_then_resumes([9.0]))  # the resume body fails it: handled
    assert LOG == ["resumed with 9.0", "unjammed (at the spawn)", "result None"]
    used = HANDLES["meter"]
    with pytest.raises(Exception, match="already used"):
        used.resume(1.0)


@command
def work(ctx, name: str, seconds: float):
    LOG.append(f"{name} start")
    yield ctx.sleep(seconds)
    LOG.append(f"{name} end")


@goal
def nested_blocks(ctx):
    """TDL::

    with (SERIAL) { a(); with (PARALLEL) { b(); c(); } d(); }
    setup: with (SERIAL) { e(); f(); }
    spawn g() with serial setup;
    """
    with ctx.block(serial=True):
        ctx.spawn(work("a", 0.02))
        with ctx.block():  # parallel: cancels the serial for its own tasks
            ctx.spawn(work("b", 0.04))
            ctx.spawn(work("c", 0.01))
        ctx.spawn(work("d", 0.01))
    with ctx.block("setup", serial=True):
        ctx.spawn(work("e", 0.01))
        ctx.spawn(work("f", 0.01))
    ctx.spawn(work("g", 0.0), serial="setup")


def test_with_blocks_are_units_an_inner_parallel_cancels_the_outer_serial() -> None:
    LOG.clear()
    Executive(strict=True).run(nested_blocks())
    at = {x: LOG.index(x) for x in LOG}
    # a, then b and c at once, then d after both.
    assert at["a end"] < at["b start"] and at["a end"] < at["c start"]
    assert at["c end"] < at["b end"] < at["d start"]  # c did not wait for b: parallel
    # The labelled block is one unit: g waits for all of it (e, then f).
    assert at["e end"] < at["f start"] and at["f end"] < at["g start"]
    # The two top-level blocks are independent of each other.
    assert at["e start"] < at["a end"]


@goal
def terminates_a_block(ctx):
    with ctx.block("workers"):
        ctx.spawn(work("w1", 5.0))
        ctx.spawn(work("w2", 5.0))
    ctx.spawn(work("other", 0.05))
    yield ctx.sleep(0.02)
    ctx.terminate("workers")


def test_terminating_a_block_terminates_each_of_its_tasks() -> None:
    LOG.clear()
    root = Executive(strict=True).run(terminates_a_block())
    assert sorted(LOG) == ["other end", "other start", "w1 start", "w2 start"]
    assert [c.terminated for c in root.children] == [True, True, False]
