"""The controller and behaviors on the wall clock (realtime mode), across processes."""

from __future__ import annotations

import math

import pytest

from behaviors.tasks import hold, move_to, rotate
from tdl import goal
from tests.behaviors.rig import Rig, robot


@pytest.mark.timeout(60)
def test_a_robot_stops_when_its_goal_is_reached_in_realtime(procs, sock_dir) -> None:
    scenario = {"robots": [robot("r1", "spar-carrier", 0.0, 0.0)]}
    with Rig(procs, sock_dir, scenario, mode="realtime") as rig:
        rig.run(move_then_wait_simple())
        before = next(r for r in rig.world().robots if r.name == "r1")
        rig.run(hold("r1", 1.0))
        after = next(r for r in rig.world().robots if r.name == "r1")
    print(before, after)
    assert math.hypot(before.x - 0.5, before.y - 0.2) < 1e-3
    # A second later it has not moved: the controller's last command was a stop.
    assert math.hypot(after.x - before.x, after.y - before.y) < 1e-9
    assert abs(after.theta - before.theta) < 1e-9


@goal
def move_then_wait_simple(ctx):
    yield move_to("r1", 0.5, 0.2, 0.3)
    yield rotate("r1", 1e-4)
