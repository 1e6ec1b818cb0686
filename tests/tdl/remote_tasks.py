"""Tasks that both agents of the distributed tests define (same module, same names)."""

from __future__ import annotations

from tdl import TaskException, command, goal
from tests.ipc.msgs import Pong


class GripLost(TaskException):
    force: float
    part: str = "spar"


@command
def foo(ctx, seconds: float):
    yield ctx.sleep(seconds)
    return f"foo done on {ctx.agent}"


@goal
def remote_goal(ctx, n: int):
    from tdl import PREVIOUS

    for i in range(n):
        ctx.spawn(foo(0.01), label=f"step[{i}]", serial=PREVIOUS)


@command
def remote_fail(ctx, force: float):
    yield ctx.sleep(0.05)
    raise GripLost(force, part="rib")


@command
def long_remote(ctx):
    yield ctx.sleep(30)


@command
def answer_with_a_message(ctx, n: int):
    """A result that is a bus message (a behavior's reply often is), not plain data."""
    yield ctx.sleep(0.01)
    return {"reply": Pong(n), "all": [Pong(n), Pong(n + 1)]}
