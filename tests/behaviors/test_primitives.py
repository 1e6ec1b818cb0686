"""Each motion primitive, in lockstep, with the simulator, controllers and behaviors in
separate processes: it ends within 1 mm and 0.1 degree of its goal."""

from __future__ import annotations

import math

import pytest

from behaviors import Motion, move_to, rotate, rotate_about, translate
from tdl import UnhandledFailure, goal
from tests.behaviors.rig import Rig, robot

MM, DEG = 1e-3, math.radians(0.1)


@goal
def primitives(ctx, name: str):
    results = []
    results.append((yield translate(name, 0.7, -0.3)))
    results.append((yield rotate(name, math.radians(75))))
    results.append((yield rotate_about(name, 1.0, 1.5, math.radians(-120))))
    results.append((yield move_to(name, 0.4, 0.9, math.radians(30))))
    return results


@goal
def primitives_in_degrees(ctx, name: str):
    yield move_to(name, 0.4, 0.9, 90.0)


@pytest.mark.timeout(180)
def test_each_primitive_ends_within_a_millimetre_and_a_tenth_of_a_degree(procs, sock_dir):
    scenario = {"robots": [robot("r1", "spar-carrier", 0.0, 0.0, 10.0)]}
    with Rig(procs, sock_dir, scenario) as rig:
        root = rig.run(primitives("r1"))
        assert root.achieved, rig.executive.dump()
        for res in root.result:
            print(res)
            assert isinstance(res, Motion) and res.error_m <= MM and res.error_rad <= DEG
        final = next(r for r in rig.world().robots if r.name == "r1")
        # A heading in degrees by mistake is refused, naming radians and the fix.
        with pytest.raises(UnhandledFailure, match=r"ValueError.*radians.*math\.radians\(90\.0\)"):
            rig.run(primitives_in_degrees("r1"))
    # Where each primitive should have ended, computed here independently.
    x, y, th = 0.7, -0.3, math.radians(10 + 75)
    a = math.radians(-120)
    dx, dy = x - 1.0, y - 1.5
    x, y = 1.0 + math.cos(a) * dx - math.sin(a) * dy, 1.5 + math.sin(a) * dx + math.cos(a) * dy
    th += a
    # Each result is where the robot ended: its pose, not a contact point.
    expected = [
        (0.7, -0.3, math.radians(10)),
        (0.7, -0.3, math.radians(85)),
        (x, y, th),
        (0.4, 0.9, math.radians(30)),
    ]
    for res, (ex, ey, eth) in zip(root.result, expected, strict=True):
        assert math.hypot(res.pose.x - ex, res.pose.y - ey) <= MM
        assert abs(math.remainder(res.pose.theta - eth, math.tau)) <= DEG
    last = root.result[-1].pose
    assert math.hypot(last.x - final.x, last.y - final.y) < 1e-9
    assert math.hypot(final.x - 0.4, final.y - 0.9) <= MM
    assert abs(math.remainder(final.theta - math.radians(30), 2 * math.pi)) <= DEG
    # ...and the rotation about the point passed through its own end pose on the way
    ends = [(p.robots[0].x, p.robots[0].y) for p in rig.poses]
    assert min(math.hypot(ex - x, ey - y) for ex, ey in ends) <= MM
