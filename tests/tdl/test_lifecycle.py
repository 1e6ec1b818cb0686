"""The four-interval life cycle and its implicit parent-child rules."""

from __future__ import annotations

from transitions import Machine

from tdl import Executive, command, goal
from tdl import lifecycle as L
from tests.tdl.helpers import Trace


@command
def noop(ctx):
    return 1


@goal
def parent(ctx):
    ctx.spawn(noop(), label="a")
    ctx.spawn(noop(), label="b")


def test_machines_are_transitions_machines_and_the_table_follows_them() -> None:
    for i, m in L.MACHINES.items():
        assert isinstance(m, Machine)
        states = L.TERMINATION_STATES if i == L.TERMINATION else L.WORKING_STATES
        for trigger, ev in m.events.items():
            t = L.TRIGGERS.index(trigger)
            for src, (tr,) in ev.transitions.items():
                assert L.TABLE[i][states.index(src)][t] == states.index(tr.dest)
    # Illegal steps are -1: a completed interval cannot start again.
    assert L.TABLE[L.EXECUTION][L.DONE][L.START] == -1
    assert L.TABLE[L.HANDLING][L.PENDING][L.FINISH] == -1


def test_a_command_goes_through_handling_expansion_execution_in_order() -> None:
    ex = Executive()
    tr = Trace(ex)
    node = ex.run(noop(), label="c")
    expected = [
        (i, p)
        for i in ("handling", "expansion", "execution")
        for p in ("enabled", "active", "completed")
    ]
    got = [(i, p) for who, i, p in tr.events if who == "c"]
    print(got)
    assert got == expected
    assert node.achieved and node.result == 1
    assert node.interval_state("handling") == "handled"
    assert node.interval_state("execution") == "achieved"
    assert node.interval_state("termination") == "alive"


def test_parent_rules_children_inside_the_parent_intervals() -> None:
    ex = Executive()
    tr = Trace(ex)
    root = ex.run(parent(), label="p")
    for child in ("a", "b"):
        # a child cannot start expansion before its parent does...
        assert tr.before(("p", "expansion", "active"), (child, "expansion", "active"))
        # ...and the parent's expansion cannot end before the child's
        assert tr.before((child, "expansion", "completed"), ("p", "expansion", "completed"))
        # the same for execution
        assert tr.before(("p", "execution", "active"), (child, "execution", "active"))
        assert tr.before((child, "execution", "completed"), ("p", "execution", "completed"))
    assert root.achieved and all(c.achieved for c in root.children)


def test_finished_nodes_persist_for_inspection_unless_asked_not_to() -> None:
    ex = Executive()
    root = ex.run(parent())
    assert [c.label for c in root.children] == ["a", "b"]
    lean = Executive(persist=False)
    root2 = lean.run(parent())
    assert root2.achieved and root2.children == []


@goal
def long_chain(ctx, n: int):
    from tdl import PREVIOUS

    for i in range(n):
        ctx.spawn(noop(), serial=PREVIOUS)
        if i % 100 == 99:
            yield ctx.sleep(0)  # let the earlier ones start: releases then come from events


def test_a_long_chain_released_one_by_one_does_not_recurse() -> None:
    ex = Executive()
    root = ex.run(long_chain(5000))
    assert root.achieved and len(root.children) == 5000
    assert all(c.achieved for c in root.children)
