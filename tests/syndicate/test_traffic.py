"""Intersections crossed one robot at a time: two robots on crossing routes, real processes."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import box

from behaviors.tasks import move_to
from simulator.geometry import Pose
from simulator.model import load_kinds
from syndicate.traffic import IntersectionManager, footprint, swept, travel
from syndicate.world import load_factory
from tdl import goal
from tests.behaviors.rig import Rig, robot

KIND = load_kinds()["spar-carrier"]
CROSSING = load_factory().regions["Intersection1"].polygon  # x 8.1..11.9, y -1.7..0.8
EAST = [Pose(7.0, -1.0, 0.0), Pose(13.0, -1.0, 0.0)]  # a across, west to east
# b across, south to north: as far from the crossing point as a, so both would meet there
NORTH = [Pose(10.0, -4.0, math.pi / 2), Pose(10.0, 2.0, math.pi / 2)]
SCENARIO = {
    "robots": [robot("a", "spar-carrier", 7.0, -1.0), robot("b", "spar-carrier", 10.0, -4.0, 90.0)]
}


def test_a_swept_footprint_covers_the_line_and_the_turn() -> None:
    line = swept(KIND, Pose(0, 0, 0), Pose(2, 0, 0))
    assert line.area == pytest.approx(2 * 0.5 + 0.6 * 0.5, rel=1e-6)  # the hull of two boxes
    turned = swept(KIND, Pose(0, 0, 0), Pose(0, 0, math.pi / 2))
    assert turned.contains(footprint(KIND, Pose(0, 0, math.pi / 4)).buffer(-1e-6))
    manager = IntersectionManager({"X": box(1.0, -1.0, 2.0, 1.0)})
    assert manager.crossed(line) == ["X"] and manager.crossed(footprint(KIND, Pose(0, 0, 0))) == []


@goal
def both(ctx, manager: IntersectionManager | None):
    if manager is None:  # no management: each drives straight through
        ctx.spawn(move_to("a", 13.0, -1.0, 0.0), on="a")
        ctx.spawn(move_to("b", 10.0, 2.0, math.pi / 2), on="b")
        return
    ctx.spawn(travel(manager, KIND, "a", EAST[1:]))
    ctx.spawn(travel(manager, KIND, "b", NORTH[1:]))


def inside(rig: Rig) -> list[set[str]]:
    """Who is in the intersection at every simulated step."""
    return [
        {p.name for p in m.robots if footprint(KIND, Pose(p.x, p.y, p.theta)).intersects(CROSSING)}
        for m in rig.poses
    ]


@pytest.mark.timeout(120)
def test_two_robots_are_never_in_the_intersection_at_once(procs, sock_dir) -> None:
    manager = IntersectionManager({"Intersection1": CROSSING})
    with Rig(procs, sock_dir, SCENARIO, executives=True) as rig:
        rig.run(both(manager))
        final = {r.name: r for r in rig.world().robots}
    occupancy = inside(rig)
    print(manager.stats(), max(len(o) for o in occupancy))
    assert max(len(o) for o in occupancy) == 1  # one at a time...
    assert {n for o in occupancy for n in o} == {"a", "b"}  # ...and both went through
    # The first to ask passed at once; the other waited, then went.
    assert manager.stats() == {"Intersection1": {"passages": 2, "waits": 1}}
    first = next(o for o in occupancy if o)
    last_of_first = max(i for i, o in enumerate(occupancy) if first <= o)
    (second,) = {"a", "b"} - first
    assert min(i for i, o in enumerate(occupancy) if second in o) > last_of_first
    assert rig.collisions == []
    assert math.hypot(final["a"].x - 13.0, final["a"].y + 1.0) < 1e-3
    assert math.hypot(final["b"].x - 10.0, final["b"].y - 2.0) < 1e-3


@pytest.mark.timeout(120)
def test_without_the_manager_the_same_routes_collide(procs, sock_dir) -> None:
    with Rig(procs, sock_dir, SCENARIO, executives=True) as rig:
        rig.run(both(None))
    assert max(len(o) for o in inside(rig)) == 2
    assert {frozenset((c.a, c.b)) for c in rig.collisions} == {frozenset(("a", "b"))}
