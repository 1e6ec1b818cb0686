"""The geometry of rib insertion, checked with real polygons of the ladder's data."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import Polygon
from shapely.ops import unary_union

from simulator.geometry import Pose
from simulator.model import Reader, load_kinds
from syndicate.fleet import holds
from syndicate.insertion import (
    TARGET_REACH,
    alternative_hold,
    catcher_start,
    catcher_sweep,
    grip_pose,
    in_the_way,
    posts_side,
    rear_spar_of,
    rib_plan,
)
from syndicate.traffic import footprint
from syndicate.world import load_world

WORLD = load_world()
LADDER, FACTORY = WORLD.ladder, WORLD.factory
KINDS = load_kinds()
CATCHER, CARRIER = KINDS["rib-catcher"], KINDS["spar-carrier"]
ROW = FACTORY.lanes["catcher_row_y"]


def polygon(part, pose: Pose) -> Polygon:
    """A part's outline at ``pose``, from its shapes as the simulator reads them."""
    shapes = Reader("wing_ladder.json").shapes({"shapes": part.shapes()}, "shapes", part.name)
    return unary_union([Polygon([pose.apply(*v) for v in s.vertices()]) for s in shapes])


SPARS = unary_union([polygon(s, FACTORY.assembled(s)) for s in LADDER.spars])


def motion(plan) -> list[Pose]:
    """The rib's poses through its insertion, finely sampled."""
    out = []
    start = Pose(plan.mouth[0], plan.mouth[1], plan.travel_heading)
    for i in range(101):  # along between the spars
        out.append(
            Pose(
                start.x + (plan.turn.x - start.x) * i / 100,
                start.y + (plan.turn.y - start.y) * i / 100,
                plan.travel_heading,
            )
        )
    for i in range(101):  # the turn in place to the entry tilt
        t = plan.travel_heading + (plan.turn.theta - plan.travel_heading) * i / 100
        out.append(Pose(plan.turn.x, plan.turn.y, t))
    for i in range(101):  # sliding in to the pivot
        out.append(
            Pose(
                plan.turn.x + (plan.contact.x - plan.turn.x) * i / 100,
                plan.turn.y + (plan.contact.y - plan.turn.y) * i / 100,
                plan.contact.theta,
            )
        )
    angle = plan.final.theta - plan.contact.theta
    for i in range(201):  # the rotation about the pivot
        out.append(plan.contact.rotated_about(*plan.pivot, angle * i / 200))
    return out


@pytest.mark.parametrize("rib", [r.name for r in LADDER.ribs])
def test_a_rib_goes_in_without_touching_a_spar_or_a_post(rib) -> None:
    part = LADDER.part(rib)
    plan = rib_plan(part, LADDER, FACTORY, CATCHER, FACTORY.lanes)
    poses = motion(plan)
    # The rotation about the pivot ends exactly at the assembled pose.
    assert poses[-1].distance(plan.final) < 1e-9
    assert abs(poses[-1].theta - plan.final.theta) < 1e-12
    gaps = [polygon(part, p).distance(SPARS) for p in poses]
    print(rib, f"least gap {min(gaps) * 1000:.2f} mm")
    assert min(gaps) > 0.0
    # In place it sits flush with its posts: within a millimetre, not touching.
    assert 0.0 < gaps[-1] <= 0.001
    # The flipped end rib goes in from -x, outside its posts; the others from +x.
    assert plan.side == (-1.0 if part.flipped else 1.0)
    assert math.copysign(1.0, plan.turn.x - plan.final.x) == plan.side


@pytest.mark.parametrize("rib", [r.name for r in LADDER.ribs])
def test_the_rib_taps_the_target_only_at_the_end(rib) -> None:
    part = LADDER.part(rib)
    plan = rib_plan(part, LADDER, FACTORY, CATCHER, FACTORY.lanes)
    target = Polygon([plan.catcher.apply(*v) for v in CATCHER.tool.vertices()])
    final = polygon(part, plan.final)
    # The target stands about TARGET_REACH into the rib's place (so the tap is a contact;
    # the spar's angle and the rib's taper tilt its edge against the rib's face a little).
    depth = target.intersection(final).bounds
    assert TARGET_REACH / 2 < depth[2] - depth[0] < 1.5 * TARGET_REACH
    # ...and meets the rib only in the last quarter degree of its rotation (2 mm at the
    # rib's rear end).
    angle = plan.final.theta - plan.contact.theta
    first = next(
        i
        for i in range(1001)
        if polygon(part, plan.contact.rotated_about(*plan.pivot, angle * i / 1000)).intersects(
            target
        )
    )
    assert 0 < abs(angle) * (1 - first / 1000) < math.radians(0.25)
    # The catcher arrives swung and turns about the target's centre, which stays put.
    start = catcher_start(plan)
    assert start.rotated_about(*plan.target, plan.catcher_swing).distance(plan.catcher) < 1e-9
    assert math.hypot(start.x - plan.target[0], start.y - plan.target[1]) == pytest.approx(
        CATCHER.tool.center[0]
    )


def rear_carriers() -> dict[str, Pose]:
    spar = rear_spar_of(LADDER)
    pose = FACTORY.assembled(spar)
    return {
        f"c{i}": grip_pose(pose, off, posts_side(spar), spar.width)
        for i, off in enumerate(holds(spar.length))
    }


def test_a_carrier_in_the_catchers_way_is_found_and_an_alternative_hold_is_clear() -> None:
    plans = {r.name: rib_plan(r, LADDER, FACTORY, CATCHER, FACTORY.lanes) for r in LADDER.ribs}
    carriers = rear_carriers()
    way = {
        r: in_the_way(catcher_sweep(p, CATCHER, ROW), carriers, CARRIER) for r, p in plans.items()
    }
    print(way)
    # The carrier at the first hold (0.825 m from the centre) stands where rib-2's catcher
    # must go; rib-3's station is between the holds.
    assert way["rib-2"] == ["c0"] and way["rib-3"] == []
    sweep = catcher_sweep(plans["rib-2"], CATCHER, ROW)
    later = [catcher_sweep(plans[r], CATCHER, ROW) for r in ("rib-3", "rib-4", "rib-5")]
    spar = rear_spar_of(LADDER)
    pose = FACTORY.assembled(spar)
    off = alternative_hold(
        spar, pose, sweep, later, list(carriers.values()), holds(spar.length)[0], CARRIER
    )
    new = grip_pose(pose, off, posts_side(spar), spar.width)
    base = footprint(CARRIER, new)
    assert not base.intersects(sweep)
    assert all(not base.intersects(footprint(CARRIER, p)) for p in carriers.values())
    assert abs(off) <= spar.length / 2
    # Nothing is clear on a spar crowded with carriers: a clear error, not a bad hold.
    crowd = [grip_pose(pose, x / 10, posts_side(spar), spar.width) for x in range(-16, 17, 4)]
    with pytest.raises(ValueError, match="no hold on rear-spar is clear"):
        alternative_hold(spar, pose, sweep, later, crowd, 0.0, CARRIER)
