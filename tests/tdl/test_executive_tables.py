"""What an agent's tasks share is the executive's (``ctx.resources``), not a module global,
so that two executives in one process each give their own tasks their own; and what
starting a node's execution does is one entry of the kernel's table per kind."""

from __future__ import annotations

from tdl import Executive, goal


@goal
def read_map(ctx, key: str):
    return ctx.resources[key]


def test_each_executive_gives_its_tasks_its_own_resources() -> None:
    a, b = Executive(name="a"), Executive(name="b")
    a.resources["map"], b.resources["map"] = "hangar", "yard"
    ra, rb = a.run(read_map("map")), b.run(read_map("map"))
    assert (ra.result, rb.result) == ("hangar", "yard")


def test_each_kind_of_execution_is_one_entry_of_the_kernels_table() -> None:
    import pytest

    from tdl.rules import EXECUTIONS, RULES, Rules
    from tdl.tasks import Kind

    assert set(Executive()._executions) == set(EXECUTIONS)
    assert {r.execution for r in RULES.values()} <= set(EXECUTIONS)
    assert [k for k, r in RULES.items() if r.body] == [Kind.COMMAND]
    with pytest.raises(ValueError, match="execution 'dream'"):
        Rules(Kind.GOAL, expands=True, waits_for_parent=True, execution="dream")
