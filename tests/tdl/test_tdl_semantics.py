"""Where TDL 1.5.3's manual and runtime define a behaviour, ours is the same (issue #15).

Each test is written from TDL's documented behaviour, not from our code: the TDL
construct it mirrors is in its docstring.
"""

from __future__ import annotations

import time

import pytest

from tdl import (
    CHILD,
    PREVIOUS,
    SELF,
    ConstraintCycle,
    ConstraintError,
    Executive,
    TaskException,
    achieved,
    command,
    event,
    goal,
    handler,
    monitor,
)
from tests.tdl.helpers import Trace

LOG: list[str] = []


@command
def note(ctx, text: str):
    LOG.append(text)
    return text


@command
def pause(ctx, seconds: float):
    yield ctx.sleep(seconds)
    LOG.append(f"paused {seconds}")


# ------------------------------------------------------------ SELF's own intervals


@goal
def waits_on_its_own_handling(ctx):
    """``spawn note() with disable achievement until SELF handling enabled``."""
    ctx.spawn(
        note("self"),
        label="self",
        disable_until=event(SELF, "handling", "enabled"),
        disable_interval="execution",
    )


@goal
def waits_on_its_own_execution(ctx):
    """``disable handling until SELF achievement completed``: a real cycle."""
    ctx.spawn(note("never"), disable_until=achieved(CHILD))


def test_a_later_interval_may_wait_on_an_earlier_one_of_the_same_task() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    ex.run(waits_on_its_own_handling())
    assert LOG == ["self"]
    assert tr.before(("self", "handling", "enabled"), ("self", "execution", "active"))
    assert SELF is CHILD  # TDL's SELF, in a constraint of the task being spawned


def test_only_a_real_cycle_is_a_cycle_and_says_why() -> None:
    with pytest.raises(Exception) as info:
        Executive().run(waits_on_its_own_execution())
    text = str(info.value)
    assert "ConstraintCycle" in text
    assert "its handling cannot wait on its own execution" in text


# ------------------------------------------------------------ PREVIOUS with no previous


@goal
def first_waits_after_previous(ctx):
    """``disable for 0.05 after PREVIOUS achievement completed`` on the first spawn."""
    ctx.spawn(note("first"), label="first", disable_for=0.05, disable_after=achieved(PREVIOUS))


@goal
def first_terminates_at_previous(ctx):
    """``terminate at PREVIOUS achievement completed`` on the first spawn."""
    ctx.spawn(pause(5.0), label="long", terminate_at=achieved(PREVIOUS))


def test_previous_with_no_previous_task_counts_as_already_happened() -> None:
    LOG.clear()
    ex = Executive()
    t0 = time.monotonic()
    ex.run(first_waits_after_previous())
    took = time.monotonic() - t0
    assert LOG == ["first"] and 0.05 <= took < 2.0  # it waited just the 0.05 s
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    t0 = time.monotonic()
    root = ex.run(first_terminates_at_previous())
    assert time.monotonic() - t0 < 2.0 and LOG == []  # terminated at once, not after 5 s
    assert tr.has("long", "termination", "completed") and root.achieved


# ------------------------------------------------------------ tasks never spawned


@goal
def refers_to_a_task_never_spawned(ctx):
    """``spawn note() with serial ghost;`` where ``ghost`` was never spawned, and a
    ``terminate at ghost achievement completed``: no-ops whose events have happened."""
    ctx.spawn(note("after ghost"), label="a", serial="ghost")
    ctx.spawn(pause(5.0), label="b", terminate_at=achieved("ghost"))


def test_a_constraint_on_a_task_never_spawned_is_a_no_op_with_a_warning(caplog) -> None:
    LOG.clear()
    ex = Executive()
    t0 = time.monotonic()
    with caplog.at_level("WARNING", logger="tdl"):
        root = ex.run(refers_to_a_task_never_spawned())
    assert root.achieved and LOG == ["after ghost"] and time.monotonic() - t0 < 2.0
    a = root.children[0]
    assert a.warnings == [
        "serial: no task labelled 'ghost' in refers_to_a_task_never_spawned "
        "or above (taken as done, as TDL does)"
    ]
    assert "no task labelled 'ghost'" in caplog.text


def test_strict_mode_keeps_the_error_for_a_label_that_names_no_task() -> None:
    ex = Executive(strict=True)
    with pytest.raises(Exception) as info:
        ex.run(refers_to_a_task_never_spawned())
    assert "ConstraintError" in str(info.value) and "no task labelled 'ghost'" in str(info.value)
    assert issubclass(ConstraintCycle, ConstraintError)


# ------------------------------------------------------------ monitors with no period


@monitor
def watcher(ctx):
    LOG.append(f"activation {ctx.activation}")


@goal
def activates_its_monitor(ctx):
    m = ctx.spawn(watcher(), label="watcher")
    yield ctx.sleep(0.05)
    LOG.append("nothing yet" if not any(x.startswith("activation") for x in LOG) else "early")
    ctx.activate(m)
    ctx.activate(m)
    yield ctx.sleep(0.02)
    ctx.terminate(m)


def test_a_monitor_with_no_period_runs_only_when_activated_and_ends_when_terminated() -> None:
    LOG.clear()
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(activates_its_monitor())
    assert LOG == ["nothing yet", "activation 1", "activation 2"]
    assert tr.has("watcher", "termination", "completed") and root.achieved
    m = root.children[0]
    assert m.activations == 2 and not m.achieved


# ------------------------------------------------------------ on_terminate of an unstarted task


@goal
def terminated_before_it_started(ctx):
    """A task terminated while its handling is still disabled: TDL spawns no ON TERMINATE."""
    first = ctx.spawn(pause(0.05), label="first")
    later = ctx.spawn(pause(0.05), label="later", serial=first, on_terminate=note("cleanup"))
    ctx.terminate(later)


@goal
def terminated_while_running(ctx):
    t = ctx.spawn(pause(1.0), label="t", on_terminate=note("cleanup"))
    yield ctx.sleep(0.05)
    ctx.terminate(t)


def test_on_terminate_runs_only_for_a_task_that_had_started() -> None:
    LOG.clear()
    Executive().run(terminated_before_it_started())
    assert "cleanup" not in LOG
    LOG.clear()
    Executive().run(terminated_while_running())
    assert LOG == ["cleanup"]


# ------------------------------------------------------------ a handler that fails in turn


class Broke(TaskException):
    pass


class WorseStill(TaskException):
    pass


@command
def breaks(ctx):
    raise Broke()


@handler(Broke)
def first_aid(ctx):
    yield ctx.sleep(0.02)
    LOG.append("first aid fails")
    raise WorseStill()


@handler(WorseStill)
def surgeon(ctx):
    yield ctx.sleep(0.05)
    LOG.append("surgeon done")


@goal
def chain_of_handlers(ctx):
    ctx.spawn(breaks(), label="breaks", handlers=[first_aid()])
    ctx.spawn(note("successor"), label="successor", serial=PREVIOUS)


def test_a_successor_waits_for_the_whole_chain_of_handlers() -> None:
    LOG.clear()
    ex = Executive()
    root = ex.spawn(chain_of_handlers(), handlers=[surgeon()])
    ex.run_until(lambda: root.done, timeout=5.0)
    assert root.done and not root.failed
    assert LOG == ["first aid fails", "surgeon done", "successor"]


# ------------------------------------------------------------ EXPAND_FIRST with serial blocks


@goal
def serial_block(ctx):
    """``with (SERIAL) { b(); c(); }``: c's handling waits for b's achievement."""
    ctx.spawn(note("b"), label="b")
    ctx.spawn(note("c"), label="c", serial=PREVIOUS)


@goal
def expands_first(ctx, nested: bool):
    """``spawn a() with expand_first`` where a's body is a serial block (or holds one)."""
    if nested:
        ctx.spawn(serial_block(), label="inner")
    else:
        serial_block.body(ctx)  # the same block, as a's own children


def test_expand_first_runs_serial_blocks_to_completion(caplog) -> None:
    for nested in (False, True):
        LOG.clear()
        ex = Executive()
        tr = Trace(ex)
        root = ex.spawn(expands_first(nested), expand_first=True)
        ex.run_until(lambda r=root: r.done, timeout=5.0)
        assert root.achieved and LOG == ["b", "c"], nested
        # Expansion first, still: what can be expanded before execution is.
        assert tr.before(("b", "expansion", "completed"), ("expands_first", "execution", "active"))
        assert tr.before(("b", "execution", "completed"), ("c", "handling", "active"))
