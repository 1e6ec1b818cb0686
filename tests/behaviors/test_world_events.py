"""Grabbing, collisions, contact sensors, lifts and jump detection, in lockstep across processes."""

from __future__ import annotations

import math

import pytest

from behaviors import (
    BehaviorFailed,
    Contact,
    Motion,
    grab,
    lift,
    move_until_contact,
    rotate_about,
    translate,
)
from tdl import UnhandledFailure, goal
from tests.behaviors.rig import Rig, robot, spar


def test_grabbing_a_part_that_does_not_touch_the_tool_fails_with_a_clear_reason(procs, sock_dir):
    scenario = {
        "robots": [robot("c1", "spar-carrier", 0.0, -1.0, 90.0)],
        "parts": [spar("spar", 0.0, 0.0)],
    }
    with Rig(procs, sock_dir, scenario) as rig:
        with pytest.raises(UnhandledFailure) as info:
            rig.run(grab("c1", "spar"))
        exc = info.value.exception
        assert isinstance(exc, BehaviorFailed)
        print(exc.reason)
        assert exc.reason == "the tool of c1 does not touch spar (gap 570 mm)"
        assert all(not r.holding for r in rig.world().robots)


@goal
def drive_through(ctx):
    yield translate("a", 2.0, 0.0)


def test_a_path_through_another_robot_produces_a_collision_event(procs, sock_dir):
    scenario = {
        "robots": [robot("a", "spar-carrier", 0.0, 0.0), robot("b", "rib-carrier", 1.0, 0.0)]
    }
    with Rig(procs, sock_dir, scenario) as rig:
        rig.run(drive_through())
        world = rig.world()
    hits = [(c.a, c.b) for c in rig.collisions]
    print(rig.collisions)
    assert ("a", "b") in hits
    c = rig.collisions[0]
    assert 0.2 < c.x < 1.0 and abs(c.y) < 0.3  # where they met, between the two
    assert world.collisions >= 1


@goal
def overshoot(ctx, track: str):
    # 90 degrees about a point 1 m away at 3 rad/s and 20 ms steps: 3.4 degrees a step.
    return (yield rotate_about("r", 0.0, 1.0, math.radians(90) + 0.004, track=track))


def test_jump_detection_finalizes_an_overshooting_curved_motion(procs, sock_dir):
    scenario = {"robots": [robot("r", "rib-carrier", 0.0, 0.0)]}
    with Rig(procs, sock_dir, scenario) as rig:
        # The paper's velocity mode, fast: it jumps across the goal and finalizes.
        rig.bus.publish  # noqa: B018 - (the rig is ready)
        root = rig.run(overshoot("velocity"))
        res = root.result
        final = next(r for r in rig.world().robots if r.name == "r")
    print(res)
    assert isinstance(res, Motion) and res.jumped
    assert math.hypot(res.x - final.x, res.y - final.y) <= 1e-3  # where it ended
    goal_x = 0.0 + math.sin(math.radians(90) + 0.004) * 1.0
    goal_y = 1.0 - math.cos(math.radians(90) + 0.004) * 1.0
    assert math.hypot(final.x - goal_x, final.y - goal_y) <= 1e-3
    assert abs(
        math.remainder(final.theta - (math.radians(90) + 0.004), 2 * math.pi)
    ) <= math.radians(0.1)


@goal
def attach_target(ctx):
    # The rib-catcher's target (at the end of its arm) approaches the post until contact.
    return (yield move_until_contact("catcher", 1.0, 0.0, part="post"))


def test_move_until_the_target_touches_the_post(procs, sock_dir):
    post = {
        "name": "post",
        "kind": "post",
        "shapes": [{"circle": {"center_m": [0, 0], "radius_m": 0.03}}],
        "pose": {"x_m": 1.5, "y_m": 0.0},
    }
    scenario = {"robots": [robot("catcher", "rib-catcher", 0.0, 0.0)], "parts": [post]}
    with Rig(procs, sock_dir, scenario) as rig:
        root = rig.run(attach_target())
        res = root.result
        me = next(r for r in rig.world().robots if r.name == "catcher")
    print(res, me)
    assert isinstance(res, Contact) and res.part == "post"
    assert 1.46 < res.x < 1.5 and abs(res.y) < 0.05  # where it touched: the post's face
    # It stopped when the target (front face at 0.86 m) met the post (at 1.47 m): ~0.61 m
    assert 0.58 < me.x < 0.64
    assert rig.contacts and rig.contacts[0].part == "post"
    assert rig.collisions == []


@goal
def no_contact(ctx):
    yield move_until_contact("catcher", 0.3, 0.0)


def test_move_until_contact_fails_when_nothing_is_met(procs, sock_dir):
    scenario = {"robots": [robot("catcher", "rib-catcher", 0.0, 0.0)]}
    with Rig(procs, sock_dir, scenario) as rig:
        with pytest.raises(UnhandledFailure) as info:
            rig.run(no_contact())
    assert info.value.exception.reason == "no contact within 0.300 m"


@goal
def under_the_spar(ctx, lowered: bool):
    yield grab("holder", "spar")  # the spar is held, as in the ladder
    yield grab("carrier", "rib")
    yield translate("carrier", 0.0, 0.5)
    if lowered:
        yield lift("carrier", False)  # sets the rib down where it is
    yield translate("carrier", 0.0, 1.5)  # through under the spar


@pytest.mark.parametrize("lowered", [True, False])
def test_a_rib_carrier_passes_under_a_held_spar_only_with_its_lift_lowered(
    procs, sock_dir, lowered
):
    rib = {
        "name": "rib",
        "kind": "rib",
        "shapes": [{"box": {"center_m": [0, 0], "size_m": [0.2, 0.3]}}],
        "pose": {"x_m": 0.0, "y_m": 0.0},
    }
    scenario = {
        "robots": [
            robot("carrier", "rib-carrier", 0.0, 0.0),
            robot("holder", "spar-carrier", 1.2, 1.61, -90.0),
        ],
        "parts": [rib, spar("spar", 0.0, 1.25, length=3.0)],
    }
    with Rig(procs, sock_dir, scenario) as rig:
        root = rig.run(under_the_spar(lowered))
        world = rig.world()
    assert root.achieved, rig.executive.dump()
    rib_now = next(p for p in world.parts if p.name == "rib")
    me = next(r for r in world.robots if r.name == "carrier")
    assert abs(me.y - 2.0) < 1e-6
    print(lowered, rig.collisions)
    if lowered:
        assert abs(rib_now.y - 0.5) < 1e-6 and rib_now.holders == []  # set down, left there
        assert rig.collisions == [] and not me.lift_up
    else:
        # Fingers up (and the rib on them) run into the held spar.
        assert {frozenset((c.a, c.b)) for c in rig.collisions} & {
            frozenset(("carrier", "spar")),
            frozenset(("rib", "spar")),
        }


def test_a_group_grab_is_all_or_none(procs, sock_dir):
    from behaviors import group_grab

    scenario = {
        "robots": [
            robot("c1", "spar-carrier", -0.6, -0.39, 90.0),
            robot("c2", "spar-carrier", 0.6, -0.39, 90.0),
            robot("far", "spar-carrier", 3.0, -2.0, 90.0),
        ],
        "parts": [spar("spar", 0.0, 0.0)],
    }
    with Rig(procs, sock_dir, scenario) as rig:
        with pytest.raises(UnhandledFailure) as info:
            rig.run(group_grab(["c1", "c2", "far"], "spar"))
        assert info.value.exception.robot == "far"
        assert "does not touch spar" in info.value.exception.reason
        assert all(not r.holding for r in rig.world().robots)  # none took it
        rig.run(group_grab(["c1", "c2"], "spar"))
        world = rig.world()
    assert {r.name for r in world.robots if r.holding == ["spar"]} == {"c1", "c2"}
    assert rig.collisions == []
