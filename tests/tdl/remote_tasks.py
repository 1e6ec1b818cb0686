"""Tasks that both agents of the distributed tests define (same module, same names)."""

from __future__ import annotations

from tdl import TaskException, command, goal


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
