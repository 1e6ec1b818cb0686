"""Intersections crossed one robot at a time: two robots on crossing routes, real processes."""

from __future__ import annotations

import math

import pytest
from shapely.geometry import Point, Polygon, box
from shapely.ops import unary_union

from behaviors.commands import move_to
from simulator.geometry import Pose
from simulator.model import load_kinds
from syndicate.traffic import IntersectionManager, footprint, reserve, swept, travel
from syndicate.world import load_factory
from tdl import Executive, goal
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


@pytest.mark.parametrize("kind", sorted(load_kinds()))
def test_a_footprint_is_its_shapes_placed_vertex_by_vertex_as_a_pose_places_them(kind) -> None:
    # The base is made once in the kind's frame and moved (the layout's search places
    # tens of thousands): the same floor as placing every shape's vertices and uniting.
    k = load_kinds()[kind]
    for pose in (Pose(0, 0, 0), Pose(3.2, -1.7, 0.61), Pose(-0.4, 9.1, -2.9)):
        by_vertex = unary_union(
            [Polygon([pose.apply(*v) for v in s.vertices()]) for s in k.footprint]
        )
        got = footprint(k, pose)
        assert got.symmetric_difference(by_vertex).area < 1e-12
        assert got.area == pytest.approx(by_vertex.area, rel=1e-12)
        if len(k.footprint) == 1:  # one shape: every vertex, bit for bit
            corners = {pose.apply(*v) for v in k.footprint[0].vertices()}
            assert set(got.exterior.coords) == corners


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


# --------------------------------------------------------------- many intersections


@goal
def cross(ctx, manager: IntersectionManager, robot: str, names: list[str], log: list):
    yield reserve(manager, names, robot)
    log.append((robot, "in", tuple(sorted(n for n, r in manager.regions.items() if r.holder))))
    yield ctx.sleep(0.05)
    log.append((robot, "out"))
    for n in names:
        manager.release(n, robot)


@goal
def opposite(ctx, manager: IntersectionManager, log: list):
    # a crosses I1 then I2, b the other way: taken one at a time, each would hold its first
    # and wait forever for its second.
    ctx.spawn(cross(manager, "a", ["I1", "I2"], log))
    ctx.spawn(cross(manager, "b", ["I2", "I1"], log))
    ctx.spawn(cross(manager, "c", ["I3"], log))


def test_a_crossing_takes_all_its_intersections_at_once_so_none_deadlocks() -> None:
    manager = IntersectionManager(
        {n: box(i * 4.0, 0.0, i * 4.0 + 2.0, 2.0) for i, n in enumerate(("I1", "I2", "I3"))}
    )
    log: list = []
    Executive().run(opposite(manager, log), timeout=5.0)
    print(log)
    assert [e for e in log if e[1] == "in"][:2] == [
        ("a", "in", ("I1", "I2")),
        ("c", "in", ("I1", "I2", "I3")),
    ]
    # b goes in when a is out; c, asleep as long as a, may or may not be out by then.
    b_in = next(i for i, e in enumerate(log) if e[:2] == ("b", "in"))
    assert log.index(("a", "out")) < b_in and {"I1", "I2"} <= set(log[b_in][2])
    assert {e[0] for e in log if e[1] == "out"} == {"a", "b", "c"}
    assert manager.stats() == {
        "I1": {"passages": 2, "waits": 1},
        "I2": {"passages": 2, "waits": 1},
        "I3": {"passages": 1, "waits": 0},
    }


def test_the_floor_is_held_where_a_robot_stands_and_reserved_where_it_moves() -> None:
    manager = IntersectionManager({})
    manager.stand("a", footprint(KIND, Pose(3.0, 3.0, 0.0)))
    manager.stand("b", footprint(KIND, Pose(0.0, 0.0, 0.0)))
    through_a = swept(KIND, Pose(0.0, 0.0, 0.0), Pose(6.0, 6.0, 0.0))
    (holder,) = manager.take_floor(["b"], through_a)
    assert holder[0] == "a" and footprint(KIND, Pose(3.0, 3.0, 0.0)).covers(Point(holder[1]))
    assert manager.floor["b"].equals(footprint(KIND, Pose(0.0, 0.0, 0.0)))  # unchanged
    # Touching is not holding; a group reserves its floor together.
    beside = footprint(KIND, Pose(3.6, 3.0, 0.0))  # the 0.6 m long bases meet edge to edge
    assert manager.take_floor(["c"], beside) == []
    group = swept(KIND, Pose(0.0, 0.0, 0.0), Pose(0.0, -2.0, 0.0))
    assert manager.take_floor(["b", "d"], group) == []
    assert manager.floor["b"] is group and manager.floor["d"] is group
    assert [n for n, _ in manager.take_floor(["e"], group)] == ["b", "d"]


SQUARE = {
    "robots": [robot("a", "spar-carrier", 0.0, 3.0), robot("b", "spar-carrier", 3.0, 0.0, 90.0)]
}


@goal
def meet(ctx, manager: IntersectionManager):
    # Routes that cross at (3, 3), where no intersection is declared.
    ctx.spawn(travel(manager, KIND, "a", [Pose(6.0, 3.0, 0.0)]))
    ctx.spawn(travel(manager, KIND, "b", [Pose(3.0, 6.0, math.pi / 2)]))


@pytest.mark.timeout(120)
def test_routes_that_cross_anywhere_wait_for_the_floor_instead_of_colliding(
    procs, sock_dir
) -> None:
    manager = IntersectionManager({})
    for name, pose in (("a", Pose(0.0, 3.0, 0.0)), ("b", Pose(3.0, 0.0, math.pi / 2))):
        manager.stand(name, footprint(KIND, pose))
    with Rig(procs, sock_dir, SQUARE, executives=True) as rig:
        rig.run(meet(manager))
        final = {r.name: r for r in rig.world().robots}
    assert rig.collisions == []
    assert manager.floor_waits == 1
    assert math.hypot(final["a"].x - 6.0, final["a"].y - 3.0) < 1e-3
    assert math.hypot(final["b"].x - 3.0, final["b"].y - 6.0) < 1e-3
    # Where each holds the floor now: where it stopped.
    assert manager.floor["a"].equals(footprint(KIND, Pose(6.0, 3.0, 0.0)))
