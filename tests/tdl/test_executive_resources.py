"""What an agent's tasks share is the executive's (``ctx.resources``), not a module global:
two executives in one process each give their own tasks their own."""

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
