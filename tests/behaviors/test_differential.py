"""Differential-drive bases: plans made feasible for them, refusals that say why, and a
simulated one that never moves sideways (lockstep, the simulator, controllers and
behaviors in processes of their own)."""

from __future__ import annotations

import itertools
import math

import pytest

from behaviors import GroupInfeasible, move_to, rotate_about, translate
from behaviors.commands import BehaviorFailed, group_rotate, group_translate
from behaviors.plans import differential_route, facing, off_axle_m, sideways_m
from behaviors.unicycle import Approach, track
from simulator.geometry import Pose, integrate, wrap
from simulator.model import load_kinds
from syndicate.traffic import feasible_route
from tdl import UnhandledFailure, goal
from tests.behaviors.rig import Rig, robot

MM, DEG = 1e-3, math.radians(0.1)


def test_a_route_for_a_differential_base_turns_drives_and_turns() -> None:
    start = Pose(0.0, 0.0, 0.0)
    legs = differential_route(start, Pose(1.0, 1.0, 0.0))
    assert [(round(p.x, 9), round(p.y, 9), round(math.degrees(p.theta), 6)) for p in legs] == [
        (0.0, 0.0, 45.0),
        (1.0, 1.0, 45.0),
        (1.0, 1.0, 0.0),
    ]
    # Behind it: it backs up rather than turning round (a turn of 45, not 135 degrees).
    assert math.degrees(facing(start, -1.0, -1.0)) == pytest.approx(45.0)
    assert math.degrees(facing(start, -1.0, 1.0)) == pytest.approx(-45.0)
    # Along its heading already: one leg, the line; every leg of a route is feasible.
    assert differential_route(start, Pose(2.0, 0.0, 0.0)) == [Pose(2.0, 0.0, 0.0)]
    route = feasible_route(start, [Pose(1.0, 0.0, 0.0), Pose(1.0, 2.0, math.pi), Pose(0.0, 2.0, 0)])
    at = start
    for leg in route:
        assert sideways_m(at, leg.x - at.x, leg.y - at.y) < 1e-9
        moved, turned = at.distance(leg) > 1e-9, abs(wrap(leg.theta - at.theta)) > 1e-9
        assert moved != turned, (at, leg)  # a line or a turn, never both
        at = leg
    assert at == Pose(0.0, 2.0, 0.0)
    assert off_axle_m(start, 0.0, 1.0) == 0.0 and off_axle_m(start, 0.83, 0.0) == 0.83


def test_the_unicycle_law_takes_out_a_sideways_error_while_it_drives() -> None:
    # A base 20 mm left of a line along +x and 5 degrees off, the plan at 0.3 m/s: it never
    # moves sideways, and is back on the line within a millimetre after 3 m.
    dt, v = 0.02, 0.3
    pose = Pose(0.0, 0.02, math.radians(5.0))
    worst = 0.0
    for i in range(500):
        plan = Pose(v * dt * i, 0.0, 0.0)
        twist = track((v, 0.0, 0.0), pose.relative(plan), 3.0)
        assert twist[1] == 0.0
        pose = integrate(pose, *twist, dt)
        worst = max(worst, abs(pose.y))
    assert abs(pose.y) < 1e-3 and abs(pose.theta) < math.radians(0.1)
    assert abs(pose.x - v * dt * 500) < 0.01
    assert worst < 0.025  # no overshoot beyond where it began (damped)
    # The approach to a pose 5 mm to its side: it turns, drives, turns back; never sideways.
    a = Approach(True, 1.5, 0.05, 0.3, 2e-4, math.radians(0.01), 1e-3)
    pose, goal_pose = Pose(0.0, 0.0, 0.0), Pose(0.0, 0.005, 0.0)
    for _ in range(2000):
        twist = a.twist(pose.relative(goal_pose))
        if twist is None:
            break
        assert twist[1] == 0.0
        pose = integrate(pose, *twist, dt)
    assert twist is None and pose.distance(goal_pose) < 2e-4


def test_the_diff_drive_kind_comes_from_data() -> None:
    k = load_kinds()["diff-drive"]
    assert k.drive == "differential" and k.max_speed == 0.4
    assert load_kinds()["rib-catcher"].drive == "omni"


@goal
def moves(ctx, name: str):
    results = [(yield move_to(name, 1.0, 1.0, 0.0))]
    results.append((yield move_to(name, 0.2, 1.5, math.radians(-90))))
    return results


@goal
def sideways(ctx, name: str):
    yield translate(name, 0.5, 0.0)


@goal
def about_ahead(ctx, name: str):
    yield rotate_about(name, 1.0, 0.0, 0.5)


@goal
def about_axle(ctx, name: str, x: float, y: float, theta: float):
    # A point on its axle line, 0.5 m to its left: it turns about it, driving forward.
    left = Pose(x, y, theta).apply(0.0, 0.5)
    return (yield rotate_about(name, left[0], left[1], math.radians(60)))


@goal
def group_sideways(ctx, names: list[str]):
    yield group_translate(names, 0.0, 0.4)


@goal
def group_about_centre(ctx, names: list[str]):
    yield group_rotate(names, 0.0, 3.0, math.radians(30))


@pytest.fixture(scope="module")
def rig():
    scenario = {
        "robots": [
            robot("d1", "diff-drive", 0.0, 0.0, 0.0),
            robot("d2", "diff-drive", 0.0, 3.0, 90.0),
            robot("o1", "spar-carrier", 0.0, 4.5, 0.0),
        ]
    }
    with Rig(None, None, scenario) as r:
        yield r


@pytest.mark.timeout(240)
def test_a_differential_base_moves_to_any_pose_and_never_sideways(rig) -> None:
    root = rig.run(moves("d1"))
    assert root.achieved, rig.executive.dump()
    ends = [(1.0, 1.0, 0.0), (0.2, 1.5, math.radians(-90))]
    for res, (x, y, th) in zip(root.result, ends, strict=True):
        assert math.hypot(res.pose.x - x, res.pose.y - y) <= MM
        assert abs(wrap(res.pose.theta - th)) <= DEG
    # Every step's motion was along its heading: from each pose to the next, the sideways
    # part (in the heading's frame at either end) is rounding only.
    track_ = [next(r for r in p.robots if r.name == "d1") for p in rig.poses]
    worst, turned = 0.0, 0.0
    for a, b in itertools.pairwise(track_):
        pa = Pose(a.x, a.y, a.theta)
        worst = max(worst, abs(pa.relative(Pose(b.x, b.y, b.theta)).y))
        turned += abs(wrap(b.theta - a.theta))
    assert worst < 1e-6
    # It turned to face each line and back: 45 + 45 degrees, then 32 (it backs up along
    # the second line, 148 degrees off its heading) and 58 to its heading.
    assert math.degrees(turned) == pytest.approx(180.0, abs=0.1)
    assert rig.world().collisions == 0


@pytest.mark.timeout(240)
def test_a_motion_a_differential_base_cannot_do_is_refused_naming_why(rig) -> None:
    with pytest.raises(UnhandledFailure, match=r"differential base.*0\.500 m sideways"):
        rig.run(sideways("d1"))
    ahead = r"differential base.*off its axle line, ahead"
    with pytest.raises(UnhandledFailure, match=ahead) as info:
        rig.run(about_ahead("d1"))
    assert isinstance(info.value.exception, BehaviorFailed)
    here = next(r for r in rig.world().robots if r.name == "d1")
    root = rig.run(about_axle("d1", here.x, here.y, here.theta))
    assert root.achieved and root.result.error_m <= MM
    assert abs(wrap(root.result.pose.theta - here.theta - math.radians(60))) <= DEG
    # A group of d2 (differential, facing +y) and o1 (omnidirectional): along x is
    # sideways for d2, refused before any member starts; along y it goes.
    with pytest.raises(UnhandledFailure, match=r"GroupInfeasible.*d2.*sideways") as g:
        rig.run(group_sideways_x(["d2", "o1"]))
    assert isinstance(g.value.exception, GroupInfeasible)
    before = {r.name: (r.x, r.y) for r in rig.world().robots}
    root = rig.run(group_sideways(["d2", "o1"]))  # along d2's heading: feasible
    assert root.achieved
    after = {r.name: (r.x, r.y) for r in rig.world().robots}
    for n in ("d2", "o1"):
        assert after[n][1] - before[n][1] == pytest.approx(0.4, abs=MM)
    # The rotation about a point off d2's axle line is refused before any member moves.
    with pytest.raises(UnhandledFailure, match=r"GroupInfeasible.*off its axle line"):
        rig.run(group_about_centre(["d2", "o1"]))
    assert {r.name: (r.x, r.y) for r in rig.world().robots} == after


@goal
def group_sideways_x(ctx, names: list[str]):
    yield group_translate(names, 0.4, 0.0)
