"""A behaviour of a test's own, added in one entry: a square of side ``side`` m, counter-
clockwise, the heading held, back where it began (as a user's module would add one)."""

from __future__ import annotations

from behaviors.messages import Goal
from behaviors.registry import behavior


def _square(robot: str, args: dict[str, float], text: dict[str, str]) -> list[Goal]:
    s = args["side"]
    return [Goal(0, robot, "line", dx=dx, dy=dy) for dx, dy in ((s, 0), (0, s), (-s, 0), (0, -s))]


behavior("square", goals=_square)
