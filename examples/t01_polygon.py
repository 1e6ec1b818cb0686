"""Tutorial 1: a task tree of your own. A robot drives a square with guarded moves.

The TDL tutorial's polygon, in Python: each side is a guarded move then a
turn. The sides are spawned with sequential expansion and sequential
achievement on the previous side, so a side is planned while the one before
it is driven. A guarded move is a bounded move watched by a polling monitor;
when the monitor sees an obstacle in range it stops the move and fails with
``GuardedMoveFailure(distance_left)``. An exception handler attached to each
side takes it: it drives a detour around the obstacle, then ends the failed
move, and the square goes on.

The robot and its obstacle are a stub world in this file (no bus, no
simulator), so the example shows only the executive. Run it:

    python examples/t01_polygon.py
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from tdl import (
    PREVIOUS,
    Executive,
    TaskException,
    achieved,
    command,
    goal,
    handler,
    monitor,
    started,
)


@dataclass
class Robot:
    """A point robot: a pose in the plane (m, rad) and a log of where it has been."""

    x: float = 0.0
    y: float = 0.0
    heading: float = 0.0
    trail: list[tuple[float, float]] = field(default_factory=list)

    def step(self, forward: float, left: float = 0.0) -> None:
        c, s = math.cos(self.heading), math.sin(self.heading)
        self.x += forward * c - left * s
        self.y += forward * s + left * c
        self.trail.append((round(self.x, 3), round(self.y, 3)))


ROBOT = Robot()
PROGRESS = {"moved": 0.0}  # how far the current bounded move has gone (m)
OBSTACLE = (1.0, 0.5)  # a post in the middle of the second side (m)
SPEED = 2.0  # m/s
DT = 0.01  # s, the control period of the stub robot


def range_to_obstacle(robot: Robot) -> float:
    """Distance ahead to the obstacle if it is in the robot's path (m), else infinity."""
    dx, dy = OBSTACLE[0] - robot.x, OBSTACLE[1] - robot.y
    ahead = dx * math.cos(robot.heading) + dy * math.sin(robot.heading)
    across = -dx * math.sin(robot.heading) + dy * math.cos(robot.heading)
    return ahead if ahead > 0 and abs(across) < 0.1 else math.inf


class GuardedMoveFailure(TaskException):
    """An obstacle stopped a guarded move."""

    distance_left: float


@command
def bounded_move(ctx, distance: float):
    """Drive ``distance`` m straight ahead at SPEED."""
    moved = PROGRESS["moved"] = 0.0
    while moved < distance - 1e-9:
        step = min(SPEED * DT, distance - moved)
        ROBOT.step(step)
        moved = PROGRESS["moved"] = moved + step
        yield ctx.sleep(DT)
    return moved


@monitor(period=DT)
def watch_for_obstacles(ctx, distance: float):
    """Each period: is the obstacle closer than 0.25 m ahead? Then stop the move and fail."""
    if range_to_obstacle(ROBOT) < 0.25:
        ctx.trigger()
        ctx.terminate("move")  # stop the robot: end the bounded move
        raise GuardedMoveFailure(distance_left=distance - PROGRESS["moved"])


@goal
def guarded_move(ctx, distance: float):
    ctx.spawn(bounded_move(distance), label="move")
    # The watch starts with the move (its execution) and ends with it. Note that
    # this body runs when the side is *planned*, possibly while the robot is still
    # driving the previous side: read the world in the commands, not here.
    ctx.spawn(
        watch_for_obstacles(distance),
        label="guard",
        activate_at=started("move"),
        terminate_at=achieved("move"),
    )


@command
def turn(ctx, angle: float):
    yield ctx.sleep(0.05)
    ROBOT.heading += angle


@command
def sidestep(ctx, left: float):
    for _ in range(10):
        ROBOT.step(0.0, left / 10)
        yield ctx.sleep(DT)


@handler(GuardedMoveFailure)
def detour(ctx):
    """Go around: step aside, drive past, step back; then end the failed guarded move."""
    left = ctx.exception.distance_left
    print(f"  obstacle ahead at ({ROBOT.x:.2f}, {ROBOT.y:.2f}): {left:.2f} m left; taking a detour")
    yield sidestep(0.3)
    yield bounded_move(left)
    yield sidestep(-0.3)
    ctx.terminate("guarded")


@goal
def side(ctx, i: int, length: float):
    print(f"side {i + 1}: planned")
    yield ctx.spawn(guarded_move(length), label="guarded")
    yield turn(math.pi / 2)
    print(f"side {i + 1}: done at ({ROBOT.x:+.2f}, {ROBOT.y:+.2f})")


@goal
def polygon(ctx, sides: int, length: float):
    with ctx.constraints(sequential_expansion=PREVIOUS, sequential_achievement=PREVIOUS):
        for i in range(sides):
            ctx.spawn(side(i, length), label=f"side[{i}]", handlers=[detour()])


def main() -> None:
    ex = Executive()
    root = ex.run(polygon(4, 1.0), timeout=30)
    print()
    print("\n".join(line for line in ex.dump(root).splitlines() if "activation" not in line))
    print(
        f"\nback at ({ROBOT.x:+.3f}, {ROBOT.y:+.3f}) m after {len(ROBOT.trail)} steps: "
        f"{'closed the square' if math.hypot(ROBOT.x, ROBOT.y) < 1e-6 else 'off'}"
    )


if __name__ == "__main__":
    main()
