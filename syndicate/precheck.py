"""The pre-run check: a world whose layout cannot work is refused before any process starts.

:func:`check_world` lays out the world (:func:`syndicate.layout.layout`) and
sweeps the robots' planned motions over it, with the robot kinds' footprints:

- every robot's parking space lies in its lot, clear of the next space;
- every part's depot slot lies in the depot, clear of the other parts;
- the ladder, and the spar-carriers holding it, fit in the station;
- the lanes and rows lie on the factory floor, each with room for the robot
  that drives it; the rib-carrier's road fits in the link corridor;
- the spar-carriers' approach legs meet no part lying on the floor;
- each spar's carry (searched by the layout) exists: a route whose swept floor
  stays on the floor, clear of the parts, the rib-carrier's road and the
  spars placed before it (their order in time);
- the parking lot reaches the depot and the station by the connections;
- the rib-carrier's lane and road, the outer column and the rows behind the
  ladder clear the spars in the depot and the carriers holding the ladder;
- the roster has the robots the steps need, and a spare spar-carrier when a
  post attachment will find a carrier in the catcher's way.

Each problem names the place (a region, a part, a robot, a lane) and where
(m). ``syndicate demo`` prints them and exits with code 2.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

from shapely.geometry import box
from shapely.ops import unary_union

from simulator.geometry import Pose, wrap
from simulator.model import RobotKind
from syndicate.fleet import holds
from syndicate.frame import to_file
from syndicate.insertion import (
    CLEARANCE,
    alternative_hold,
    catcher_sweep,
    grip_pose,
    in_the_way,
    part_outline,
    posts_side,
    rear_spar_of,
    rib_carrier_sweep,
    rib_plan,
)
from syndicate.layout import (
    Layout,
    LayoutError,
    _half,
    approach_legs,
    derive_lanes,
    floor,
    group_parts,
    layout,
    link_corridor,
    radius,
    road_band,
    spar_team,
)
from syndicate.traffic import footprint, swept
from syndicate.world import World

TOUCH = 0.001  # m: shapes may touch, not overlap by more


@dataclass(frozen=True)
class Problem:
    """One reason the world cannot work: what, and where (m)."""

    place: str
    what: str
    x: float | None = None
    y: float | None = None

    def __str__(self) -> str:
        at = f" at ({self.x:.2f}, {self.y:.2f}) m" if self.x is not None else ""
        return f"{self.place}: {self.what}{at}"


def _at(g) -> tuple[float, float]:
    p = g.representative_point()
    return p.x, p.y


def _outside(inner, outer) -> tuple[float, float] | None:
    """A point of ``inner`` not covered by ``outer`` (None: covered)."""
    rest = inner.difference(outer.buffer(TOUCH))
    return None if rest.is_empty else _at(rest)


def _overlap(a, b) -> tuple[float, float] | None:
    both = a.buffer(-TOUCH).intersection(b.buffer(-TOUCH))
    return None if both.is_empty else _at(both)


def check_world(world: World, kinds: dict[str, RobotKind]) -> tuple[Layout | None, list[Problem]]:
    """The world's layout and every problem found with it (an empty list: it can work).
    The layout is in the run's frame; the problems' places are ``factory.json``'s
    (:mod:`syndicate.frame`)."""
    lay, problems = _check(world, kinds)
    f = world.factory
    return lay, [
        p
        if p.x is None or p.y is None
        else dataclasses.replace(p, **dict(zip("xy", to_file(f, p.x, p.y), strict=True)))
        for p in problems
    ]


def _check(world: World, kinds: dict[str, RobotKind]) -> tuple[Layout | None, list[Problem]]:
    problems: list[Problem] = []
    for kind in ("spar-carrier", "rib-carrier", "rib-catcher"):
        if kind not in kinds:
            problems.append(Problem("robot kinds", f"no kind {kind!r} (the steps need one)"))
    if problems:
        return None, problems
    _check_roster(world, kinds, problems)
    _check_connected(world, problems)
    _check_plan(world, problems)
    if problems:
        return None, problems
    _check_parking(world, kinds, problems)
    _check_depot(world, problems)
    _check_station(world, kinds, problems)
    try:
        lay = layout(world, kinds)
    except LayoutError as exc:
        problems.append(Problem("layout", str(exc)))
        try:  # the lanes may still be there to check, when a route is what failed
            lanes = {**derive_lanes(world, kinds), **world.factory.lanes}
        except LayoutError:
            return None, problems
        _check_lanes(world, kinds, Layout(lanes, {}), problems)
        return None, problems
    _check_lanes(world, kinds, lay, problems)
    _check_approaches(world, kinds, lay, problems)
    _check_ways(world, kinds, lay, problems)
    sweeps = catcher_sweeps(world, kinds, lay)
    held = _check_spare(world, kinds, lay, sweeps, problems)
    if held is not None:
        _check_insertions(world, kinds, lay, held, problems)
    _check_road(world, kinds, lay, sweeps, problems)
    return lay, problems


def catcher_sweeps(world: World, kinds: dict[str, RobotKind], lay: Layout) -> list[tuple]:
    """Each rib, in the order the run installs them, with the floor the rib-catcher's base
    covers for it (:func:`syndicate.insertion.catcher_sweep`), made once for the checks."""
    f, lad, cc = world.factory, world.ladder, kinds["rib-catcher"]
    row = lay.lanes["catcher_row_y"]
    ribs = sorted(lad.ribs, key=lambda r: r.station)
    return [(rib, catcher_sweep(rib_plan(rib, lad, f, cc, lay.lanes), cc, row)) for rib in ribs]


def _check_road(
    world: World,
    kinds: dict[str, RobotKind],
    lay: Layout,
    sweeps: list[tuple],
    problems: list[Problem],
) -> None:
    """The rib road, from the depot lane to the farther mouth, against the rib-catcher's way
    for each rib (down from its row, the turn about the rib's target, back up: where it
    holds a rib while the rib-carrier brings the next along the road), so the two never
    meet (they did, with the road derived on the parking lot's side and the lot beyond the
    rear spar: FloorBlocked mid-run)."""
    lanes, rc = lay.lanes, kinds["rib-carrier"]
    road_y, row_y = lanes["rib_road_y"], lanes["catcher_row_y"]
    legs = itertools.pairwise(lay.road_line())
    road = unary_union([swept(rc, Pose(*a, 0.0), Pose(*b, 0.0)) for a, b in legs])
    road = road.buffer(CLEARANCE)
    for rib, sweep in sweeps:
        hit = _overlap(road, sweep)
        if hit is not None:
            problems.append(
                Problem(
                    "lanes",
                    f"the rib road at y = {road_y:.2f} m meets the rib-catcher's way at "
                    f"{rib.name} (its row at y = {row_y:.2f} m)",
                    *hit,
                )
            )
            return


def shuffles(
    world: World, kinds: dict[str, RobotKind], lay: Layout
) -> dict[str, list[Pose]] | None:
    """The carrier shuffles the run will make: for each rib, where each carrier stands that
    a spare one replaces there (none: no shuffle), whether or not the roster has the spare
    (one serves them all: the one let go is spare again); None if one cannot be made for
    want of a hold clear of the catcher (the check says why)."""
    made: dict[str, list[Pose]] = {}
    sweeps = catcher_sweeps(world, kinds, lay)
    held = _check_spare(world, kinds, lay, sweeps, [], made, spares=1)
    return None if held is None else made


def _check_spare(
    world: World,
    kinds: dict[str, RobotKind],
    lay: Layout,
    sweeps: list[tuple],
    problems: list[Problem],
    made: dict[str, list[Pose]] | None = None,
    spares: int | None = None,
) -> list[tuple] | None:
    """The carrier shuffles the run will make, rib by rib, as the leader makes them
    (:func:`syndicate.ribs.shuffle_carriers`): each carrier in the catcher's way is replaced
    by a spare one at an alternative hold, chosen here as it will be then. A shuffle with
    no spare spar-carrier in the roster, or with no hold on the spar clear of the catcher
    and the other carriers, cannot be made: the world is refused before the run, rather
    than failing at that rib. Returns each rib with where the rear spar's carriers stand
    while it goes in (None: a shuffle cannot be made)."""
    f, lad = world.factory, world.ladder
    sc = kinds["spar-carrier"]
    needed = sum(len(holds(s.length)) for s in lad.spars)
    spare = sum(1 for m in world.roster if m.kind == "spar-carrier") - needed
    spare = spare if spares is None else spares
    rear = rear_spar_of(lad)
    at = f.assembled(rear)
    team = spar_team(rear, at, sc)
    holders = {f"hold {i}": g for i, g in enumerate(team)}
    offsets = dict(zip(holders, holds(rear.length), strict=True))
    later = [sweep for _, sweep in sweeps]
    held = []
    for k, (rib, sweep) in enumerate(sweeps):
        for offender in in_the_way(sweep, holders, sc):
            g = holders[offender]
            if made is not None:
                made.setdefault(rib.name, []).append(g)
            if spare <= 0:
                problems.append(
                    Problem(
                        "roster",
                        f"no spare spar-carrier: at {rib.name} the catcher's way meets the "
                        f"carrier at {rear.name}'s {offender}, and a shuffle needs one "
                        f"({needed} spar-carriers hold the spars, the roster has "
                        f"{needed + spare})",
                        g.x,
                        g.y,
                    )
                )
                return None
            try:
                off = alternative_hold(
                    rear, at, sweep, later[k + 1 :], list(holders.values()), offsets[offender], sc
                )
            except ValueError:
                problems.append(
                    Problem(
                        "ladder",
                        f"no hold on {rear.name} ({rear.length:.2f} m) is clear of the "
                        f"rib-catcher's way at {rib.name} and of the carriers holding it, "
                        f"for the carrier at {offender} to move to: a longer spar, the "
                        "spars further apart or nearer, or ribs spaced otherwise",
                        g.x,
                        g.y,
                    )
                )
                return None
            # The spare one takes the new hold; the one in the way parks (spare again).
            name = f"{offender}'"
            del holders[offender]
            holders[name] = grip_pose(at, off, posts_side(rear), rear.width)
            offsets[name] = off
        held.append((rib, dict(holders)))
    return held


def _check_insertions(
    world: World,
    kinds: dict[str, RobotKind],
    lay: Layout,
    held: list[tuple],
    problems: list[Problem],
) -> None:
    """Each rib's way in, as the rib-carrier drives it (:func:`rib_carrier_sweep`),
    against the carriers holding the spars then: the front spar's, and the rear spar's
    after that rib's shuffle. Spars close together put the way in over a carrier's base
    (FloorBlocked mid-run, unchecked: 2.4 m spars 0.7 m apart)."""
    f, lad = world.factory, world.ladder
    sc, rc = kinds["spar-carrier"], kinds["rib-carrier"]
    rear = rear_spar_of(lad)
    front = next(s for s in lad.spars if s is not rear)
    team = {
        f"{front.name} hold {i}": g for i, g in enumerate(spar_team(front, f.assembled(front), sc))
    }
    road_y = lay.lanes["rib_road_y"]
    for rib, holders in held:
        plan = rib_plan(rib, lad, f, kinds["rib-catcher"], lay.lanes)
        way = rib_carrier_sweep(plan, rc, road_y)
        carriers = {**team, **{f"{rear.name} {n}": g for n, g in holders.items()}}
        for name, g in carriers.items():
            hit = _overlap(way, footprint(sc, g))
            if hit is not None:
                problems.append(
                    Problem(
                        "ladder",
                        f"the rib-carrier's way in with {rib.name} meets the carrier at "
                        f"{name}: the spars {_apart(lad):.2f} m apart leave it no room "
                        "between them (spars further apart, or ribs placed otherwise)",
                        *hit,
                    )
                )
                return


def _apart(lad) -> float:
    a, b = lad.spars
    return abs(a.pose.y - b.pose.y)


def _check_plan(world: World, problems: list[Problem]) -> None:
    """What the task library takes for granted of a floor plan (docs/worlds.md): the ladder's
    span along the factory's x axis, the station east or west of the depot (at any height:
    the link may turn a corner on the way), and the parking lot beside them in y."""
    f = world.factory
    theta = math.degrees(wrap(f.cad_origin.theta))
    if abs(theta) > 10.0:
        problems.append(
            Problem(
                "station.cad_origin",
                f"theta_deg is {theta:.1f}; the ladder's span must run along the factory's "
                "x axis (within 10 degrees)",
            )
        )
    d = f.regions[f.depot].polygon.bounds
    s = f.regions[f.station].polygon.bounds
    if min(d[2], s[2]) - max(d[0], s[0]) > 0:
        problems.append(
            Problem(
                f"{f.depot} and {f.station}",
                "must lie apart along x, the station east or west of the depot (their x "
                "ranges overlap)",
            )
        )
    for lot in f.parking.values():
        y = f.regions[lot.name].polygon.centroid.y
        if min(d[1], s[1]) < y < max(d[3], s[3]):
            problems.append(
                Problem(lot.name, "must lie beside the depot and the station in y, not between")
            )


def _check_connected(world: World, problems: list[Problem]) -> None:
    """The parking lot, the depot and the station reach each other by the connections."""
    f = world.factory
    nbrs: dict[str, set[str]] = {n: set() for n in f.regions}
    for a, b in f.connections:
        nbrs[a].add(b)
        nbrs[b].add(a)
    start = next(iter(f.parking))
    seen, todo = {start}, [start]
    while todo:
        for n in nbrs[todo.pop()] - seen:
            seen.add(n)
            todo.append(n)
    for place in (f.depot, f.station):
        if place not in seen:
            problems.append(
                Problem(place, f"not connected to {start} (factory connections: {sorted(seen)})")
            )


def _check_ways(
    world: World, kinds: dict[str, RobotKind], lay: Layout, problems: list[Problem]
) -> None:
    """The rib-carrier's lane and road, the outer column and the rows behind the ladder,
    each swept by its robot, against the spars lying in the depot and the groups holding
    the ladder at the station (the ways the routes take while those stand there)."""
    f, lanes = world.factory, lay.lanes
    sc, rc = kinds["spar-carrier"], kinds["rib-carrier"]
    r_rib, r_sc = radius(rc), radius(sc)
    in_depot = unary_union([part_outline(s, f.slots[s.name]) for s in world.ladder.spars])
    placed = {
        s.name: unary_union(group_parts(s, f.assembled(s), sc)[1:]) for s in world.ladder.spars
    }
    racks = [f.slots[r.name].y for r in world.ladder.ribs]
    road_y, lane_x = lanes["rib_road_y"], lanes["depot_lane_x"]
    start_y = lay.road_way()[0][1]  # the road's leg out of the depot
    ways = {
        "the rib-carrier's lane beside the racks": (
            box(lane_x - r_rib, min(start_y, *racks) - r_rib, lane_x + r_rib, max(racks) + r_rib),
            True,
        ),
        "the rib road": (road_band(lay, r_rib, extend=r_rib), False),
        "the outer column": (
            box(
                lanes["outer_column_x"] - r_sc,
                min(lanes["corridor_y"], road_y),
                lanes["outer_column_x"] + r_sc,
                lanes["catcher_row_y"],
            ),
            False,
        ),
    }
    for name, (area, depot) in ways.items():
        for what, other in ([("a spar in the depot", in_depot)] if depot else []) + [
            (f"the carriers holding {s}", g) for s, g in placed.items()
        ]:
            hit = _overlap(area, other)
            if hit is not None:
                problems.append(Problem(f"lane: {name}", f"meets {what}", *hit))
    station = f.regions[f.station].polygon.bounds
    bands = {}
    for row, kind in (("carrier_row_y", sc), ("catcher_row_y", kinds["rib-catcher"])):
        r = radius(kind)
        bands[f"lane {row}"] = band = box(
            station[0], lanes[row] - r + 0.1, station[2], lanes[row] + r - 0.1
        )
        for s, g in placed.items():
            hit = _overlap(band, g)
            if hit is not None:
                problems.append(
                    Problem(f"lane {row}", f"a robot on it meets the carriers holding {s}", *hit)
                )
    # The obstacles, against every way above: a pillar on the rib road would stop the
    # rib-carrier mid-run (the carries have their own check, in the layout).
    areas = {f"lane: {name}": area for name, (area, _) in ways.items()} | bands
    # The corridor row: every robot's way out of the parking lot toward the station.
    depot = f.regions[f.depot].polygon.bounds
    r = max(radius(k) for k in kinds.values())
    row = lanes["corridor_y"]
    ends = (depot[0], depot[2], station[0], station[2])
    areas["lane corridor_y"] = box(min(ends), row - r, max(ends), row + r)
    for place, area in areas.items():
        for name, obstacle in f.obstacles.items():
            hit = _overlap(area, obstacle)
            if hit is not None:
                problems.append(Problem(place, f"meets the obstacle {name}", *hit))


def _check_roster(world: World, kinds: dict[str, RobotKind], problems: list[Problem]) -> None:
    have = {k: sum(1 for m in world.roster if m.kind == k) for k in kinds}
    need = sum(len(holds(s.length)) for s in world.ladder.spars)
    if have.get("spar-carrier", 0) < need:
        problems.append(
            Problem(
                "roster",
                f"{have.get('spar-carrier', 0)} spar-carriers; the spars need {need} "
                f"({', '.join(f'{s.name}: {len(holds(s.length))}' for s in world.ladder.spars)})",
            )
        )
    for kind in ("rib-carrier", "rib-catcher"):
        if have.get(kind, 0) < 1:
            problems.append(Problem("roster", f"no {kind} (the rib steps need one)"))


def _check_parking(world: World, kinds: dict[str, RobotKind], problems: list[Problem]) -> None:
    f = world.factory
    bases = []
    for m in world.roster:
        region = f.region_of(m.home.x, m.home.y)
        lot = next(iter(f.parking.values()))
        base = footprint(kinds[m.kind], m.home)
        out = _outside(base, f.regions[lot.name].polygon)
        if out is not None:
            problems.append(
                Problem(
                    lot.name,
                    f"too small for the roster: {m.name}'s space ({m.home.x:.2f}, "
                    f"{m.home.y:.2f}) m is "
                    + ("outside the lot" if region != lot.name else "not all in the lot"),
                    *out,
                )
            )
        for other, ob in bases:
            hit = _overlap(base, ob)
            if hit is not None:
                problems.append(
                    Problem(lot.name, f"spaces too close: {m.name} and {other} overlap", *hit)
                )
        bases.append((m.name, base))


def _check_depot(world: World, problems: list[Problem]) -> None:
    f = world.factory
    depot = f.regions[f.depot].polygon
    shapes = []
    for p in (*world.ladder.spars, *world.ladder.ribs):
        slot = f.slots[p.name]
        shape = part_outline(p, slot)
        out = _outside(shape, depot)
        if out is not None:
            problems.append(Problem(f.depot, f"{p.name}'s slot is not all in the depot", *out))
        for other, os_ in shapes:
            hit = _overlap(shape, os_)
            if hit is not None:
                problems.append(Problem(f.depot, f"{p.name} and {other} overlap", *hit))
        shapes.append((p.name, shape))


def _check_station(world: World, kinds: dict[str, RobotKind], problems: list[Problem]) -> None:
    f = world.factory
    station = f.regions[f.station].polygon
    room = floor(f)
    for s in world.ladder.spars:
        parts = group_parts(s, f.assembled(s), kinds["spar-carrier"])
        out = _outside(parts[0], station)
        if out is not None:
            problems.append(Problem(f.station, f"{s.name} does not fit in the station", *out))
        out = _outside(unary_union(parts[1:]), room)
        if out is not None:
            problems.append(
                Problem(f.station, f"the carriers holding {s.name} stand off the floor", *out)
            )


def _check_lanes(
    world: World, kinds: dict[str, RobotKind], lay: Layout, problems: list[Problem]
) -> None:
    f = world.factory
    room = floor(f)
    lanes = lay.lanes
    station = f.regions[f.station].polygon.bounds
    r_rib = radius(kinds["rib-carrier"])
    link = f.regions[link_corridor(f)].polygon.bounds
    start_y = lay.road_way()[0][1]  # the road's leg out of the depot, along the link
    if not link[1] + r_rib - 0.02 <= start_y <= link[3] - r_rib + 0.02:
        problems.append(
            Problem(
                link_corridor(f),
                f"too narrow for the rib-carrier's road at y = {start_y:.2f} m "
                f"(it needs {r_rib:.2f} m either side)",
            )
        )
    out = _outside(road_band(lay, r_rib - 0.02), room) if lay.road else None
    if out is not None:  # a road that turns a corner: every leg on the floor
        problems.append(Problem("rib road", "leaves the factory floor", *out))
    # Rows across the station, columns up it: a robot's base at each end must be on the floor.
    checks = {
        "carrier_row_y": ("spar-carrier", "y"),
        "catcher_row_y": ("rib-catcher", "y"),
        "rib_road_y": ("rib-carrier", "y"),
        "west_mouth_x": ("rib-carrier", "x"),
        "east_mouth_x": ("rib-carrier", "x"),
        "outer_column_x": ("spar-carrier", "x"),
    }
    for lane, (kind, axis) in checks.items():
        v = lanes[lane]
        r = radius(kinds[kind])
        if axis == "y":
            line = box(station[0] + r, v - r, station[2] - r, v + r)
        else:
            line = box(v - r, lanes["rib_road_y"] - r, v + r, lanes["catcher_row_y"] + r)
        out = _outside(line, room)
        if out is not None:
            problems.append(
                Problem(
                    f"lane {lane}",
                    f"a {kind} on it ({axis} = {v:.2f} m) leaves the factory floor",
                    *out,
                )
            )


def _check_approaches(
    world: World, kinds: dict[str, RobotKind], lay: Layout, problems: list[Problem]
) -> None:
    """The spar-carriers' ways to their holds against the parts on the floor: along the
    depot's staging row, then up beside their spar (ribs wait on racks, at height, which
    bases pass under)."""
    f = world.factory
    sc = kinds["spar-carrier"]
    staging = lay.lanes["staging_y"]
    depot = f.regions[f.depot].polygon.bounds
    half = _half(sc, 0.0, 1)  # they drive it facing along x, toward their spar
    row = box(depot[0], staging - half, depot[2], staging + half)
    for s in world.ladder.spars:
        hit = _overlap(row, part_outline(s, f.slots[s.name]))
        if hit is not None:
            problems.append(
                Problem(
                    f"{f.depot} staging row",
                    f"the carriers' row at y = {staging:.2f} m meets {s.name}",
                    *hit,
                )
            )
        others = unary_union(
            [part_outline(o, f.slots[o.name]) for o in world.ladder.spars if o is not s]
        )
        for i, grip in enumerate(spar_team(s, f.slots[s.name], sc)):
            legs = approach_legs(Pose(grip.x, staging, grip.theta), grip, staging)
            for a, b in itertools.pairwise(legs):
                hit = _overlap(swept(sc, a, b), others)
                if hit is not None:
                    problems.append(
                        Problem(
                            f"{s.name} hold {i}",
                            "a spar-carrier's way up beside the spar meets another spar",
                            *hit,
                        )
                    )
                    break
