"""What the task library needs of a world, derived from its geometry: lanes, rows, spar routes.

The factory file may set any of these itself (``lanes``, ``routes``: a real
choice of the factory's designer); what it leaves out is computed here from
the regions, the ladder at the station, the parts in the depot and the robot
kinds' footprints (docs/worlds.md, "How the task library reads a world"):

============== ==================================================================
lane           derived as
============== ==================================================================
corridor_y     the middle of the corridor between the parking lot and the station
depot_lane_x   beside the rib racks, on the station's side, clear of the raised
               fingers by :data:`MARGIN`
rib_road_y     the link corridor's (depot to station) edge on the front spar's side
               (away from the rows behind the rear spar), in by the rib-carrier's
               radius; where the link turns a corner, the road's leg in the station
               along its near edge (the corners: :attr:`Layout.road`)
west_mouth_x,  beyond each end of the spars at the station by the rib-carrier's
east_mouth_x   radius and :data:`MOUTH_GAP`
outer_column_x the station's side away from the depot, in by a carrier's radius
carrier_row_y  behind the rear spar's carriers (every hold) by :data:`ROW_GAP`
catcher_row_y  behind a carrier on that row by :data:`ROW_GAP` and more
staging_y      the depot's edge toward the parking lot, in by half a base
return_row_y   beside the rib road toward the parking lot, a rib-carrier's width and
               :data:`MARGIN` off it: where a rib-carrier drives back from a mouth
               while another waits on the road (none if it is not on the floor)
============== ==================================================================

Spar routes (a rotation about a pivot in the depot, then a transit row through
the link corridor to the station, then into place) are searched
(:func:`spar_route`): the pivot and row with the shortest carry whose swept
floor stays on the factory floor, the spar clear of the parts still in the
depot and of the rib racks, the carriers clear of the rib-carrier's road, the
staging row, the later spar's carriers' ways and the groups already placed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import networkx as nx
from shapely.geometry import LineString, MultiPolygon, Point, Polygon, box
from shapely.ops import substring, unary_union

from simulator.geometry import Pose, wrap
from simulator.model import RobotKind
from syndicate.fleet import holds
from syndicate.insertion import (
    grip_pose,
    posts_side,
    rear_spar_of,
    rib_outline,
    spar_box,
    spar_hull,
)
from syndicate.paths import (
    CarryStep,
    Clearance,
    GroupBody,
    narrowest_gap,
    passable,
    plan_carry,
)
from syndicate.traffic import footprint, swept
from syndicate.world import LANES, Factory, Ladder, Spar, World

MARGIN = 0.1  # m: the least gap the derived lanes keep to what they pass
OBSTACLE_MARGIN = 0.05  # m: the least gap anything on the floor keeps to an obstacle (a
# structured carry checks the spar's box, whose posts stand 4 cm proud of it)
MOUTH_GAP = 0.3  # m: beyond a spar's end and the rib-carrier's radius
ROW_GAP = 0.095  # m: between the rear carriers' backs and a carrier on its row
CATCHER_GAP = 0.2  # m: between a carrier on its row and the catcher on its own
OUTER_GAP = 0.41  # m: the outer column's distance from the station's side, past a radius
ROTATION_SAMPLES = 12


class LayoutError(ValueError):
    """The world's geometry leaves no room for a lane or a route; says what and where."""


@dataclass(frozen=True)
class Layout:
    """The lanes (m, :data:`syndicate.world.LANES` and ``staging_y``) and each spar's route."""

    lanes: dict[str, float]
    routes: dict[str, tuple[tuple[float, float], float]]  # spar -> (pivot, transit row y)
    derived: tuple[str, ...] = field(default=())  # which of them were computed here
    carry_order: tuple[str, ...] = field(default=())  # the spars, in the order carried
    # spar -> how its group is carried: its route's steps, or a path planned over the floor
    carries: dict[str, tuple[CarryStep, ...]] = field(default_factory=dict)
    # Whether a carry crosses the rib road: the first rib is then fetched after the carries
    # (the road is shared in time, not kept free for the whole run).
    road_shared: bool = False
    # The rib road's corners (m), from the depot lane to where its leg in the station (at
    # ``rib_road_y``) starts, where the link turns a corner; empty: the road runs straight
    # from the depot lane along ``rib_road_y``.
    road: tuple[tuple[float, float], ...] = field(default=())

    def road_way(self) -> list[tuple[float, float]]:
        """The rib road from the depot lane to the start of its leg in the station (the
        leg then runs along ``rib_road_y`` to the mouths): one point where it is straight."""
        return list(self.road) or [(self.lanes["depot_lane_x"], self.lanes["rib_road_y"])]

    def road_line(self) -> list[tuple[float, float]]:
        """The whole rib road: :meth:`road_way`, then its leg in the station on to the
        mouth farther along it."""
        way = self.road_way()
        x0 = way[-1][0]
        mouths = (self.lanes["west_mouth_x"], self.lanes["east_mouth_x"])
        far = max(mouths, key=lambda m: abs(m - x0))
        return [*way, (far, self.lanes["rib_road_y"])]

    def road_to(
        self, mouth_x: float, short: float = 0.0
    ) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
        """The rib road from the depot lane to the mouth at ``mouth_x`` (on ``rib_road_y``),
        cut ``short`` m before it (measured along the road): the points up to the cut, and
        the points on from it to the mouth (none when not cut)."""
        line = LineString([*self.road_way(), (mouth_x, self.lanes["rib_road_y"])])
        cut = max(0.0, line.length - short)
        before = list(substring(line, 0.0, cut).coords) if cut > 0 else [line.coords[0]]
        after = list(substring(line, cut, line.length).coords)[1:] if short > 0 else []
        return [(round(x, 6), round(y, 6)) for x, y in before], after

    def on_road(self, x: float, y: float, near: float = 0.3) -> bool:
        """Whether (x, y) is on the rib road (within ``near`` m) past its start at the depot
        lane (where a rib-carrier comes out from under the racks)."""
        line = self.road_line()
        x0, y0 = line[0]
        if abs(x - x0) <= near and abs(y - y0) <= near:
            return False
        return LineString(line).distance(Point(x, y)) < near


def radius(kind: RobotKind) -> float:
    """The radius of the smallest circle about the robot's centre that covers its base."""
    fp = footprint(kind, Pose(0.0, 0.0, 0.0))
    return max(math.hypot(x, y) for x, y in _points(fp))


def _points(g: Polygon | MultiPolygon) -> list[tuple[float, float]]:
    polys = list(g.geoms) if isinstance(g, MultiPolygon) else [g]
    return [pt for p in polys for pt in p.exterior.coords]


def _half(kind: RobotKind, theta: float, axis: int) -> float:
    """The base's half extent along x (axis 0) or y (axis 1) at heading ``theta``."""
    lo, hi = _bounds(footprint(kind, Pose(0.0, 0.0, theta)), axis)
    return max(-lo, hi)


def _bounds(g, axis: int) -> tuple[float, float]:
    b = g.bounds
    return (b[0], b[2]) if axis == 0 else (b[1], b[3])


def link_regions(factory: Factory) -> list[str]:
    """The corridors and intersections between the depot and the station, in order: the
    way of fewest regions by the factory's connections (the first by name of equals)."""
    ways = {n for n, r in factory.regions.items() if r.kind in ("corridor", "intersection")}
    g = nx.Graph()
    g.add_nodes_from([factory.depot, factory.station])
    ends = ways | {factory.depot, factory.station}
    g.add_edges_from((a, b) for a, b in factory.connections if a in ends and b in ends)
    try:
        path = min(nx.all_shortest_paths(g, factory.depot, factory.station))
    except nx.NetworkXNoPath:
        path = []
    if len(path) < 3 or factory.regions[path[1]].kind != "corridor":
        raise LayoutError(
            f"no corridor connects {factory.depot} to {factory.station} (factory connections)"
        )
    return path[1:-1]


def link_corridor(factory: Factory) -> str:
    """The corridor the link leaves the depot by (:func:`link_regions`' first)."""
    return link_regions(factory)[0]


def parking_corridor(factory: Factory) -> str:
    """The corridor from the parking lot toward the station: connected to both, or (failing
    that) to the parking lot and nearest the station."""
    lots = set(factory.parking)
    touching: dict[str, set[str]] = {}
    for a, b in factory.connections:
        touching.setdefault(a, set()).add(b)
        touching.setdefault(b, set()).add(a)
    cands = sorted(
        n
        for n, g in factory.regions.items()
        if g.kind == "corridor" and touching.get(n, set()) & lots
    )
    if not cands:
        raise LayoutError("no corridor leaves the parking lot (factory connections)")
    station = factory.regions[factory.station].polygon
    return min(
        cands,
        key=lambda n: (
            factory.station not in touching.get(n, set()),
            factory.regions[n].polygon.distance(station),
        ),
    )


STANDOFF = 0.06  # m: carriers drive up their lane this far back from the grip, as parts
# lie at an angle (a spar's taper) and their faces drift toward the lane along their length


def approach_legs(here: Pose, grip: Pose, staging_y: float) -> list[Pose]:
    """A spar-carrier's way from ``here`` to a grip pose in the depot: turn in place, along
    its own lane to the staging row, along the row, up beside the spar, onto the grip."""
    back = grip.compose(Pose(-STANDOFF, 0.0, 0.0))
    return [
        here,
        Pose(here.x, here.y, grip.theta),
        Pose(here.x, staging_y, grip.theta),
        Pose(back.x, staging_y, grip.theta),
        Pose(back.x, back.y, grip.theta),
        grip,
    ]


def spar_team(spar: Spar, at: Pose, kind: RobotKind) -> list[Pose]:
    """Where a spar's carriers stand to hold it, the spar at ``at``."""
    return [grip_pose(at, o, posts_side(spar), spar.width) for o in holds(spar.length)]


def group_shape(spar: Spar, at: Pose, kind: RobotKind) -> tuple[Polygon, Polygon | MultiPolygon]:
    """The spar at ``at`` (its box) and its carriers' bases holding it."""
    parts = group_parts(spar, at, kind)
    return parts[0], unary_union(parts[1:])


def _direction(factory: Factory) -> float:
    """+1 when the station lies toward +x of the depot, -1 toward -x."""
    d = factory.regions[factory.depot].polygon.centroid.x
    s = factory.regions[factory.station].polygon.centroid.x
    return 1.0 if s >= d else -1.0


def derive_lanes(world: World, kinds: dict[str, RobotKind]) -> dict[str, float]:
    """Every lane of :data:`syndicate.world.LANES` (and ``staging_y``) from the geometry."""
    f, lad = world.factory, world.ladder
    sc, rc, cc = kinds["spar-carrier"], kinds["rib-carrier"], kinds["rib-catcher"]
    east = _direction(f)
    station = f.regions[f.station].polygon.bounds
    depot = f.regions[f.depot].polygon.bounds
    link = f.regions[link_corridor(f)].polygon.bounds
    corridor = f.regions[parking_corridor(f)].polygon
    lanes: dict[str, float] = {"corridor_y": round(corridor.centroid.y, 4)}
    # Beside the rib racks, on the station's side: clear of the raised fingers.
    fingers = max(math.hypot(*v) for v in rc.tool.vertices())
    ends = []
    for r in lad.ribs:
        slot = f.slots[r.name]
        xs, _ = rib_outline(r, slot).exterior.xy
        ends.append(max(xs) if east > 0 else min(xs))
    rack_edge = max(ends) if east > 0 else min(ends)
    lanes["depot_lane_x"] = round(rack_edge + east * (fingers + MARGIN), 4)
    # The rib road: along the link corridor's edge on the front spar's side, away from
    # the rows behind the rear spar's carriers (the carriers' and the catcher's): the
    # road runs on into the station, and must not cross those rows.
    r_rib = radius(rc)
    lot_y = f.regions[next(iter(f.parking))].polygon.centroid.y
    rear = rear_spar_of(lad)
    front = next(s for s in lad.spars if s is not rear)
    out = 1.0 if f.assembled(rear).y >= f.assembled(front).y else -1.0
    lanes["rib_road_y"] = round(link[1] + r_rib + 0.01 if out > 0 else link[3] - r_rib - 0.01, 4)
    # The mouths: beyond the spars' ends at the station.
    spar_x = [
        x for s in lad.spars for x, _ in group_shape(s, f.assembled(s), sc)[0].exterior.coords
    ]
    lanes["west_mouth_x"] = round(min(spar_x) - r_rib - MOUTH_GAP, 4)
    lanes["east_mouth_x"] = round(max(spar_x) + r_rib - 0 + MOUTH_GAP, 4)
    r_sc = radius(sc)
    far = station[2] if east > 0 else station[0]
    lanes["outer_column_x"] = round(far - east * (r_sc + OUTER_GAP), 4)
    # Rows behind the rear spar's carriers (on its outer side).
    _, bases = group_shape(rear, f.assembled(rear), sc)
    lo, hi = _bounds(bases, 1)
    edge = hi if out > 0 else lo
    grip = spar_team(rear, f.assembled(rear), sc)[0].theta
    lanes["carrier_row_y"] = round(edge + out * (ROW_GAP + _half(sc, grip, 1)), 4)
    lanes["catcher_row_y"] = round(
        lanes["carrier_row_y"] + out * (_half(sc, grip, 1) + CATCHER_GAP + _half(cc, grip, 1)), 4
    )
    toward_lot = 1.0 if lot_y > (depot[1] + depot[3]) / 2 else -1.0
    edge_y = depot[3] if toward_lot > 0 else depot[1]
    lanes["staging_y"] = round(edge_y - toward_lot * (_half(sc, 0.0, 1) + 0.25), 4)
    return lanes


def carry_order(ladder: Ladder) -> tuple[str, ...]:
    """The rear spar first: its carriers' lane lies between the spars' places."""
    rear = rear_spar_of(ladder)
    return (rear.name, *(s.name for s in ladder.spars if s is not rear))


def layout(world: World, kinds: dict[str, RobotKind]) -> Layout:
    """The world's lanes and spar routes: the factory file's where it sets them, the rest
    derived (see the module's docstring).

    Raises:
        LayoutError: a lane or a route cannot be found (naming what and where).
    """
    f = world.factory
    given = dict(f.lanes)
    needed = [k for k in (*LANES, "staging_y") if k not in given]
    lanes = {**derive_lanes(world, kinds), **given} if needed else given
    road: tuple[tuple[float, float], ...] = ()
    if "rib_road_y" not in given:
        lanes["rib_road_y"], road = road_corners(world, kinds, lanes)
    way = Layout(lanes, {}, road=road)  # the lanes and road the carries keep clear of
    routes = dict(f.routes)
    order = carry_order(world.ladder)
    derived = list(needed)
    placed: list[tuple[Polygon, Polygon | MultiPolygon]] = []
    carries: dict[str, tuple[CarryStep, ...]] = {}
    road_shared = False
    for i, name in enumerate(order):
        spar = world.ladder.part(name)
        assert isinstance(spar, Spar)
        if name in routes:
            carries[name] = route_steps(spar, f, routes[name])
        else:
            others = [world.ladder.part(n) for n in order[i + 1 :]]
            route, carries[name], shares = spar_carry(world, kinds, spar, way, others, placed)
            road_shared = road_shared or shares
            if route is not None:
                routes[name] = route
            derived.append(f"routes.{name}" if route is not None else f"paths.{name}")
        placed.append(group_shape(spar, f.assembled(spar), kinds["spar-carrier"]))
    back = return_row(world, kinds, lanes) if not road else None
    if back is not None:
        lanes["return_row_y"] = back
        derived.append("return_row_y")
    return Layout(lanes, routes, tuple(derived), order, carries, road_shared, road)


def road_corners(
    world: World, kinds: dict[str, RobotKind], lanes: dict[str, float]
) -> tuple[float, tuple[tuple[float, float], ...]]:
    """The rib road's leg in the station and its corners: straight along ``rib_road_y``
    (derived along the link corridor leaving the depot) where that row runs on into the
    station; else, where the link turns a corner toward the station, along that row to
    the first column (every 5 cm from the depot lane toward the nearer mouth) whose way to
    the station's near edge is on the free floor, up or down it, and into the station
    along its near edge, in by the rib-carrier's radius. Returns the station leg's y and
    the corners (none: straight).

    Raises:
        LayoutError: no column reaches the station before the mouths.
    """
    f = world.factory
    base = radius(kinds["rib-carrier"])
    r = base + 0.01  # the road's inset from an edge, as along the link corridor
    station = f.regions[f.station].polygon.bounds
    y_a, lane = lanes["rib_road_y"], lanes["depot_lane_x"]
    if station[1] + r <= y_a <= station[3] - r:
        return y_a, ()
    y_s = round(station[1] + r if y_a < station[1] else station[3] - r, 4)
    mouth = min((lanes["west_mouth_x"], lanes["east_mouth_x"]), key=lambda m: abs(m - lane))
    room = floor(f)
    step = math.copysign(0.05, mouth - lane)
    for i in range(1, int(abs(mouth - lane) / 0.05) + 1):
        x = round(lane + step * i, 4)
        # On the floor with 2 cm to spare for its seams (as the check takes a lane).
        way = LineString([(lane, y_a), (x, y_a), (x, y_s), (mouth, y_s)]).buffer(base - 0.02)
        if room.contains(way):
            return y_s, ((lane, y_a), (x, y_a), (x, y_s))
    raise LayoutError(
        f"no rib road from {f.depot} to {f.station}: along y = {y_a:.2f} m from the depot "
        f"lane (x = {lane:.2f} m), no column before the mouth at x = {mouth:.2f} m turns "
        f"onto the floor to the station's edge at y = {y_s:.2f} m"
    )


def road_band(lay: Layout, half: float, extend: float = 0.0) -> Polygon | MultiPolygon:
    """The floor within ``half`` m of the rib road (:meth:`Layout.road_line`, its legs
    along x or y), its two ends drawn on by ``extend`` m."""
    line = lay.road_line()
    (ax, ay), (bx, by) = line[0], line[1]
    n = math.hypot(bx - ax, by - ay) or 1.0
    line[0] = (ax - extend * (bx - ax) / n, ay - extend * (by - ay) / n)
    (ax, ay), (bx, by) = line[-2], line[-1]
    n = math.hypot(bx - ax, by - ay) or 1.0
    line[-1] = (bx + extend * (bx - ax) / n, by + extend * (by - ay) / n)
    return unary_union(
        [
            box(
                min(a[0], b[0]) - half,
                min(a[1], b[1]) - half,
                max(a[0], b[0]) + half,
                max(a[1], b[1]) + half,
            )
            for a, b in itertools.pairwise(line)
        ]
    )


def return_row(world: World, kinds: dict[str, RobotKind], lanes: dict[str, float]) -> float | None:
    """The return row (see the module's docstring): beside the rib road toward the parking
    corridor, clear of a carrier on the road and of the corridor row, its way from each
    mouth down to it and along it to the depot lane on the factory floor; None if not."""
    rc = kinds["rib-carrier"]
    r = radius(rc)
    road, row = lanes["rib_road_y"], lanes["corridor_y"]
    toward = -1.0 if row < road else 1.0
    y = round(road + toward * (2 * r + MARGIN), 4)
    if abs(y - row) < 2 * r + MARGIN:
        return None  # the corridor row is too near: no room between
    room = floor(world.factory)
    lane = lanes["depot_lane_x"]
    for mouth in (lanes["west_mouth_x"], lanes["east_mouth_x"]):
        down = swept(rc, Pose(mouth, road, 0.0), Pose(mouth, y, 0.0))
        along = swept(rc, Pose(mouth, y, 0.0), Pose(lane, y, 0.0))
        if not room.contains(unary_union([down, along])):
            return None
    return y


def floor(factory: Factory) -> Polygon | MultiPolygon:
    """Where robots may be (the free floor): every region, with the gaps between touching
    ones closed, less the obstacles."""
    room = unary_union([r.polygon.buffer(0.06) for r in factory.regions.values()]).buffer(-0.05)
    room = _seams_filled(room)
    if factory.obstacles:  # kept OBSTACLE_MARGIN from: a motion is not a line on paper
        grown = [g.buffer(OBSTACLE_MARGIN, join_style="mitre") for g in factory.obstacles.values()]
        room = room.difference(unary_union(grown))
    return room


SEAM_AREA = 0.05  # m²: a hole in the floor smaller than this is a seam where regions meet


def _seams_filled(room: Polygon | MultiPolygon) -> Polygon | MultiPolygon:
    """``room`` without the specks of hole left where four regions' corners meet across
    their gaps (closing the gaps leaves one at the crossing)."""
    polys = list(room.geoms) if isinstance(room, MultiPolygon) else [room]
    kept = [
        Polygon(p.exterior, [h for h in p.interiors if Polygon(h).area >= SEAM_AREA]) for p in polys
    ]
    return kept[0] if len(kept) == 1 else MultiPolygon(kept)


def spar_route(
    world: World, kinds: dict[str, RobotKind], spar: Spar, ok: Clearance
) -> tuple[tuple[float, float], float]:
    """A pivot and a transit row for carrying ``spar`` (its group) from its depot slot to the
    station: rotate about the pivot into the assembled heading, move across to the row,
    along it through the link corridor, and across into place.

    Feasible: the group's swept floor is clear by ``ok`` (:func:`carry_clearance`). Best:
    the shortest carry.

    Raises:
        LayoutError: no pivot and row work (the message says where it was looked for).
    """
    f = world.factory
    sc = kinds["spar-carrier"]
    slot, final = f.slots[spar.name], f.assembled(spar)
    turn = wrap(final.theta - slot.theta)
    link = f.regions[link_corridor(f)].polygon.bounds
    # The group carried level must fit across the link corridor at all.
    level = Pose(0.0, 0.0, final.theta)
    parts = group_parts(spar, level, sc)
    lo, hi = _bounds(unary_union(parts), 1)
    width = link[3] - link[1]
    if hi - lo > width:
        raise LayoutError(
            f"{link_corridor(f)} is {width:.2f} m wide; {spar.name} carried through it needs "
            f"{hi - lo:.2f} m (the spar and its carriers side by side), between "
            f"y = {link[1]:.2f} and {link[3]:.2f} m"
        )
    length = spar.length
    cands: list[tuple[float, tuple[float, float], float]] = []
    offsets = [length * k / 4 for k in (-1, 0, 1)]
    for s in offsets:
        for j in range(-20, 21):
            d = j * 0.1
            p = slot.apply(s, d)
            turned = slot.rotated_about(p[0], p[1], turn)
            for row in _rows(link):
                cost = abs(row - turned.y) + abs(final.x - turned.x) + abs(final.y - row)
                cands.append((cost + 0.01 * abs(d), p, row))
    cands.sort(key=lambda c: c[0])
    turns: dict[tuple[float, float], bool] = {}
    rows = _row_clear(spar, final, link, sc, ok)
    for _, p, row in cands:
        if rows(row, slot.rotated_about(p[0], p[1], turn).x) is False:
            continue
        if _carry_ok(spar, slot, final, p, turn, row, sc, ok, turns):
            return (round(p[0], 4), round(p[1], 4)), round(row, 4)
    raise LayoutError(
        f"no route carries {spar.name} from {f.depot} to {f.station}: every pivot near its "
        f"slot and every row through {link_corridor(f)} leaves the floor or meets a part, "
        "a placed spar, or the rib-carrier's road"
    )


def carry_clearance(
    world: World,
    kinds: dict[str, RobotKind],
    spar: Spar,
    way: Layout,
    later: list,
    placed: list[tuple[Polygon, Polygon | MultiPolygon]],
    share_road: bool = False,
) -> Clearance:
    """Whether a sweep of ``spar``'s group (the spar's, its carriers' bases') is clear: on
    the free floor, the spar clear of the spars still in the depot (``later``) and of the
    rib racks, the carriers clear of those spars, of the groups already placed
    (``placed``), of the parking lots (robots wait there), of the depot's staging row and,
    unless ``share_road`` (the first rib is then fetched after the carries), of the
    rib-carrier's lane and road (``way``: the lanes and the road's corners)."""
    f, lanes = world.factory, way.lanes
    sc, rc = kinds["spar-carrier"], kinds["rib-carrier"]
    room = floor(f)
    r_rib = radius(rc)
    parts_on_floor = unary_union(
        [group_shape(s, f.slots[s.name], sc)[0] for s in later]
        + [rib_outline(r, f.slots[r.name]) for r in world.ladder.ribs]
    )
    # Where the later spars' carriers will drive: the staging row and up beside their spar.
    approaches = []
    for s in later:
        for g in spar_team(s, f.slots[s.name], sc):
            legs = approach_legs(Pose(g.x, lanes["staging_y"], g.theta), g, lanes["staging_y"])
            approaches += [swept(sc, a, b) for a, b in itertools.pairwise(legs)]
    depot = f.regions[f.depot].polygon.bounds
    half = _half(sc, 0.0, 1) + MARGIN
    staging = box(depot[0], lanes["staging_y"] - half, depot[2], lanes["staging_y"] + half)
    keep = [*approaches, *[b.buffer(MARGIN) for _, b in placed]]
    road = road_band(way, r_rib + MARGIN, extend=1.0)
    lots = [f.regions[n].polygon for n in f.parking]
    blocked_bases = unary_union([*([] if share_road else [road]), *lots, staging, *keep])
    parts_on_floor = unary_union([parts_on_floor, *[s.buffer(0.02) for s, _ in placed]])
    return Clearance(room, parts_on_floor, blocked_bases)


def route_steps(spar: Spar, factory: Factory, route: tuple[tuple[float, float], float]):
    """A structured route's carry: about the pivot into the assembled heading, across to
    the transit row, along it, across into place."""
    (px, py), row = route
    final = factory.assembled(spar)
    return (
        CarryStep("about", px, py, final.theta),
        CarryStep("line", None, row),
        CarryStep("line", final.x, None),
        CarryStep("line", final.x, final.y),
    )


def spar_carry(
    world: World,
    kinds: dict[str, RobotKind],
    spar: Spar,
    way: Layout,
    later: list,
    placed: list[tuple[Polygon, Polygon | MultiPolygon]],
) -> tuple[tuple[tuple[float, float], float] | None, tuple[CarryStep, ...], bool]:
    """How ``spar``'s group is carried: the structured route where one exists (the fewest
    motions), else a path planned over the free floor (:func:`syndicate.paths.plan_carry`);
    each with the rib road kept free first, then shared in time. Returns the route (None:
    planned), the steps, and whether the carry shares the road.

    Raises:
        LayoutError: no way exists; names the narrowest gap on the way and the group's width.
    """
    f = world.factory
    sc = kinds["spar-carrier"]
    # The planned carry's spar with its posts (they stand proud of its face: a path that
    # grazed a pillar with the box alone hit it with a post).
    origin = Pose(0.0, 0.0, 0.0)
    body = GroupBody([spar_hull(spar, origin), *group_parts(spar, origin, sc)[1:]])
    slot, final = f.slots[spar.name], f.assembled(spar)
    need = body.width()
    # The rib road kept free for the whole run first (the first rib comes along it while
    # the spars are carried), then shared in time (the first rib waits for the carries);
    # each way, the structured route first, then a path planned over the free floor.
    structured = None
    for share in (False, True):
        ok = carry_clearance(world, kinds, spar, way, later, placed, share)
        try:
            route = spar_route(world, kinds, spar, ok)
            return route, route_steps(spar, f, route), share
        except LayoutError as exc:
            structured = structured or exc
        free = ok.free()
        # The free floor narrowed by half the group's width must still join the two
        # ends, and the bases' floor each carrier's two places, or no planner will find
        # a way (it would search its whole budget); where they do, the planner searches.
        if passable(free, need, (slot.x, slot.y), (final.x, final.y)) and _bases_pass(
            body, slot, final, ok
        ):
            steps = plan_carry(body, slot, final, ok, floor(f).bounds)
            if steps is not None:
                return None, tuple(steps), share
    # Where the bases may go too (the road shared): the narrowest place on the ways.
    gap, (gx, gy) = narrowest_gap(
        free.difference(ok.keep_out), (slot.x, slot.y), (final.x, final.y)
    )
    raise LayoutError(
        f"no path for {spar.name}'s group from {f.depot} to {f.station}: the narrowest "
        f"gap is {gap:.2f} m at ({gx:.1f}, {gy:.1f}); the group needs {need:.2f} m "
        f"(the structured route: {structured})"
    )


def _bases_pass(body: GroupBody, slot: Pose, final: Pose, ok: Clearance) -> bool:
    """Whether each carrier's base, a disc as wide as its narrower side (less 5 %, for the
    floor's seams), can pass from where it holds the spar in the depot to where it holds
    it at the station over the floor the bases may cover."""
    room = ok.room.difference(ok.keep_out)
    for a, b in zip(body.at(slot)[1:], body.at(final)[1:], strict=True):
        rect = a.minimum_rotated_rectangle
        xs, ys = rect.exterior.xy
        narrow = min(math.dist((xs[i], ys[i]), (xs[i + 1], ys[i + 1])) for i in range(2))
        ca, cb = a.centroid, b.centroid
        if not passable(room, 0.95 * narrow, (ca.x, ca.y), (cb.x, cb.y)):
            return False
    return True


def _row_clear(spar: Spar, final: Pose, link: tuple, kind: RobotKind, ok: Clearance):
    """Whether the group passes the link corridor along a row, for the carries whose leg
    along the row spans the whole corridor (it starts on one side and ends on the other):
    a sweep that fails there fails every such carry, whatever the pivot. Called with the
    row and where the leg starts; None: not known (the leg does not span the corridor)."""
    known: dict[float, bool] = {}

    def clear(row: float, start_x: float) -> bool | None:
        lo, hi = sorted((start_x, final.x))
        if not (lo <= link[0] and link[2] <= hi):
            return None
        if row not in known:
            a = group_parts(spar, Pose(link[0], row, final.theta), kind)
            b = group_parts(spar, Pose(link[2], row, final.theta), kind)
            known[row] = ok(*_swept(a, b))
        return known[row]

    return clear


def _rows(link: tuple[float, float, float, float]) -> list[float]:
    """Candidate transit rows: across the link corridor every 5 cm."""
    lo, hi = link[1], link[3]
    n = int((hi - lo) / 0.05)
    return [lo + i * 0.05 for i in range(n + 1)]


def group_parts(spar: Spar, at: Pose, kind: RobotKind) -> list[Polygon]:
    """The spar's box at ``at``, then each carrier's base holding it."""
    return [spar_box(spar, at), *(footprint(kind, p) for p in spar_team(spar, at, kind))]


def _swept(a: list[Polygon], b: list[Polygon]) -> tuple[Polygon, Polygon | MultiPolygon]:
    """The floor a group covers moving straight from ``a`` to ``b`` (each piece's hull):
    the spar's, and its carriers' bases."""
    hulls = [unary_union([p, q]).convex_hull for p, q in zip(a, b)]
    return hulls[0], unary_union(hulls[1:])


def _carry_ok(spar, slot, final, pivot, turn, row, kind, ok, turns: dict) -> bool:
    """Whether every stage of the carry is clear (the rotation in sampled pieces).
    ``turns`` keeps whether the rotation about each pivot is clear: it does not depend on
    the row, and the search tries every row of a pivot."""
    if turns.get(pivot) is False:
        return False
    turned = slot.rotated_about(pivot[0], pivot[1], turn)
    legs = [
        (turned, Pose(turned.x, row, turned.theta)),
        (Pose(turned.x, row, turned.theta), Pose(final.x, row, turned.theta)),
        (Pose(final.x, row, turned.theta), final),
    ]
    # Cheap first: the legs' ends (a failed end fails the sweep too).
    for a, b in legs:
        for at in (a, b):
            parts = group_parts(spar, at, kind)
            if not ok(parts[0], unary_union(parts[1:])):
                return False
    for a, b in legs:
        if not ok(*_swept(group_parts(spar, a, kind), group_parts(spar, b, kind))):
            return False
    if pivot not in turns:
        stages = [
            group_parts(
                spar, slot.rotated_about(pivot[0], pivot[1], turn * i / ROTATION_SAMPLES), kind
            )
            for i in range(ROTATION_SAMPLES + 1)
        ]
        pieces = [_swept(a, b) for a, b in itertools.pairwise(stages)]
        turns[pivot] = ok(unary_union([p[0] for p in pieces]), unary_union([p[1] for p in pieces]))
    return turns[pivot]
