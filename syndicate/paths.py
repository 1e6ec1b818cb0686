"""Paths over the free floor for a carried group: a spar and its carriers as one rigid body.

A carry is a list of :class:`CarryStep` (a rotation about a point, a turn in place about the
spar's centre, a straight line), each of which the group primitives execute exactly
(``group_rotate``, ``group_translate``): the formation stays rigid whatever the path.

Where the structured route of :mod:`syndicate.layout` (a turn about a pivot, then a transit
row) finds no way, :func:`plan_carry` searches the group's configuration space, SE(2), with
OMPL's RRT-Connect and simplifies the path it finds (OMPL: a well-kept planner, not a search
of our own). Every state it samples is tested with the group's footprint against the free
floor (shapely); the steps made of its path are then swept exactly, piece by piece, and a
piece whose sweep is not clear is split at the path's own midpoint until it is. The planner's
generator is seeded: the same world and seed plan the same path.

When no path is found, :func:`narrowest_gap` says where the floor is too narrow: the widest
disc that can still pass from the start to the goal, and where it stops.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.ops import nearest_points, unary_union

from simulator.geometry import Pose, wrap

SEED = 1  # the planner's generator: fixed, so that a lockstep run is repeatable
RESOLUTION_M = 0.04  # how far any point of the group moves between the states tested
RANGE_M = 2.0  # the longest motion RRT-Connect adds at once (in the weighted distance)
TURN_PIECE_RAD = math.radians(3.0)  # a turn is swept in pieces of at most this
SPLITS = 6  # how many times a piece of path may be halved to find a clear sweep
PLAN_BUDGET_S = 4.0  # a try of the planner: the cluttered floors of the benchmark take 1 to 2 s


@dataclass(frozen=True)
class CarryStep:
    """One motion of a carried group, as a target for the spar's pose.

    ``about``: rotate about (``x``, ``y``) until the spar's heading is ``theta``;
    ``spin``: rotate about the spar's own centre until its heading is ``theta``;
    ``line``: translate until the spar's centre is at (``x``, ``y``) (None: keep that
    coordinate). Targets are absolute, so that a spar that lay a little off its slot still
    ends exactly where it goes.
    """

    kind: str
    x: float | None = None
    y: float | None = None
    theta: float | None = None

    def motion(self, at: Pose) -> tuple[tuple[float, ...], Pose]:
        """The group motion that does this step from spar pose ``at`` ((dx, dy) or
        (px, py, angle)), and the spar's pose after it."""
        return STEP_KINDS[self.kind](self, at)


def _about(step: CarryStep, at: Pose) -> tuple[tuple[float, ...], Pose]:
    assert step.x is not None and step.y is not None and step.theta is not None
    angle = wrap(step.theta - at.theta)
    return (step.x, step.y, angle), at.rotated_about(step.x, step.y, angle)


def _spin(step: CarryStep, at: Pose) -> tuple[tuple[float, ...], Pose]:
    assert step.theta is not None
    angle = wrap(step.theta - at.theta)
    return (at.x, at.y, angle), Pose(at.x, at.y, at.theta + angle)


def _line(step: CarryStep, at: Pose) -> tuple[tuple[float, ...], Pose]:
    x = at.x if step.x is None else step.x
    y = at.y if step.y is None else step.y
    return (x - at.x, y - at.y), Pose(x, y, at.theta)


STEP_KINDS: dict[str, Callable[[CarryStep, Pose], tuple[tuple[float, ...], Pose]]] = {
    "about": _about,
    "spin": _spin,
    "line": _line,
}


class GroupBody:
    """A group's shapes (the spar's box first, then each carrier's base) in the spar's own
    frame, placed at any pose by one affine transform each."""

    def __init__(self, parts: list[Polygon]) -> None:
        self.parts = parts
        # Every part's outline in one array, (part, vertex, xy), where all are simple
        # polygons of as many vertices (boxes, as the kinds' footprints are): placed by one
        # matrix product and made in one call. The planner asks this tens of thousands of
        # times; an affine_transform a part was 6 times slower.
        rings = [np.asarray(q.exterior.coords) for q in parts]
        same = all(not q.interiors for q in parts) and len({len(r) for r in rings}) == 1
        self._rings = np.stack(rings) if same else None
        self._array = np.array(parts, dtype=object)

    def at(self, pose: Pose) -> list[Polygon]:
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        rot = np.array([[c, s], [-s, c]])
        shift = np.array([pose.x, pose.y])
        if self._rings is not None:
            return list(shapely.polygons(self._rings @ rot + shift))
        return list(shapely.transform(self._array, lambda xy: xy @ rot + shift))

    def reach(self) -> float:
        """The farthest any point of the group is from the spar's centre (m)."""
        return max(math.hypot(x, y) for q in self.parts for x, y in q.exterior.coords)

    def width(self) -> float:
        """The least width of the group across any heading (its hull's narrowest side)."""
        rect = unary_union(self.parts).minimum_rotated_rectangle
        xs, ys = rect.exterior.xy
        sides = [math.dist((xs[i], ys[i]), (xs[i + 1], ys[i + 1])) for i in range(2)]
        return min(sides)


Clear = Callable[[Polygon, Polygon | MultiPolygon], bool]  # (spar's sweep, bases' sweep)


@dataclass
class Clearance:
    """What a carried group's sweep must keep to (made by
    :func:`syndicate.layout.carry_clearance`): called with the spar's sweep and its
    carriers' bases' sweep, says whether they are clear."""

    room: Polygon | MultiPolygon  # the free floor
    parts: Polygon | MultiPolygon  # what the spar must not meet
    keep_out: Polygon | MultiPolygon  # what the carriers' bases must not meet

    def __post_init__(self) -> None:
        prepare(self.room, self.parts, self.keep_out)  # asked thousands of times

    def __call__(self, body, bases) -> bool:
        return (
            self.room.contains(bases)
            and self.room.contains(body)
            and not body.intersects(self.parts)
            and not bases.intersects(self.keep_out)
        )

    def each(self, body: Polygon, bases: list[Polygon]) -> bool:
        """As a call, with the bases one by one: no union to make (the planner's check)."""
        return (
            self.room.contains(body)
            and not body.intersects(self.parts)
            and all(self.room.contains(b) and not b.intersects(self.keep_out) for b in bases)
        )

    def free(self) -> Polygon | MultiPolygon:
        """The floor a group may cross: the free floor less the parts on it."""
        return self.room.difference(self.parts)


def _split(parts: list[Polygon]) -> tuple[Polygon, Polygon | MultiPolygon]:
    return parts[0], unary_union(parts[1:])


def sweep_clear(body: GroupBody, start: Pose, step: CarryStep, ok: Clear) -> tuple[bool, Pose]:
    """Whether the floor the group covers doing ``step`` from ``start`` is clear, and where
    the spar ends. A turn is swept in pieces of :data:`TURN_PIECE_RAD` (each piece's hull)."""
    motion, end = step.motion(start)
    if len(motion) == 2:
        stages = [body.at(start), body.at(end)]
    else:
        px, py, angle = motion
        n = max(1, math.ceil(abs(angle) / TURN_PIECE_RAD))
        stages = [body.at(start.rotated_about(px, py, angle * i / n)) for i in range(n + 1)]
    hulls = [
        [unary_union([p, q]).convex_hull for p, q in zip(a, b, strict=True)]
        for a, b in itertools.pairwise(stages)
    ]
    spar = unary_union([h[0] for h in hulls])
    bases = unary_union([g for h in hulls for g in h[1:]])
    return ok(spar, bases), end


ARC_MIN_RAD = 0.01  # below this change of heading, a piece is a turn in place and a line
ARC_MAX_RADIUS_M = 8.0  # nor is a piece one rotation about a point further away than this


def _ways_between(a: Pose, b: Pose) -> list[list[CarryStep]]:
    """The ways to do one piece of path, fewest motions first: the one rotation that takes
    pose ``a`` to ``b`` (every rigid motion that turns is one, about a point), then a turn
    in place and a line."""
    turn = wrap(b.theta - a.theta)
    ways = []
    if abs(turn) > ARC_MIN_RAD:
        c, s = math.cos(turn), math.sin(turn)
        # c_pt solves (I - R) c_pt = b - R a
        rx, ry = b.x - (c * a.x - s * a.y), b.y - (s * a.x + c * a.y)
        det = (1 - c) ** 2 + s**2
        px = ((1 - c) * rx - s * ry) / det
        py = (s * rx + (1 - c) * ry) / det
        if math.hypot(px - a.x, py - a.y) <= ARC_MAX_RADIUS_M:
            ways.append([CarryStep("about", px, py, b.theta)])
    if abs(turn) <= 1e-6:
        return [*ways, [CarryStep("line", b.x, b.y)]]
    spin = CarryStep("spin", theta=b.theta)
    if math.hypot(b.x - a.x, b.y - a.y) <= 1e-6:
        return [*ways, [spin]]
    line = CarryStep("line", b.x, b.y)
    return [*ways, [spin, line], [line, spin]]


def _clear_way(body: GroupBody, a: Pose, b: Pose, ok: Clear) -> tuple[list[CarryStep], Pose] | None:
    """The first of the ways from ``a`` to ``b`` whose sweeps are all clear, and where the
    spar ends (None: none is)."""
    for way in _ways_between(a, b):
        here, clear = a, True
        for step in way:
            clear, here = sweep_clear(body, here, step, ok)
            if not clear:
                break
        if clear:
            return way, here
    return None


DENSE_M, DENSE_RAD = 0.25, 0.05  # the path's poses this close, for the shortcuts


def _dense(path: list[Pose]) -> list[Pose]:
    out = [path[0]]
    for a, b in itertools.pairwise(path):
        n = max(
            1,
            math.ceil(math.hypot(b.x - a.x, b.y - a.y) / DENSE_M),
            math.ceil(abs(wrap(b.theta - a.theta)) / DENSE_RAD),
        )
        t = wrap(b.theta - a.theta)
        out += [
            Pose(a.x + (b.x - a.x) * i / n, a.y + (b.y - a.y) * i / n, a.theta + t * i / n)
            for i in range(1, n)
        ]
        out.append(b)
    return out


def shortcut_steps(body: GroupBody, path: list[Pose], ok: Clear) -> list[CarryStep] | None:
    """Few steps along ``path``: from each pose, one way (:func:`_ways_between`) to the
    farthest pose of the path it reaches clear, of the poses tried (the last, then half way
    there, a quarter...); where none of those is clear, the next piece as
    :func:`steps_along` makes it. None: a piece cannot be made clear."""
    poses = _dense(path)
    out: list[CarryStep] = []
    i, at = 0, poses[0]
    last = len(poses) - 1
    while i < last:
        tries = sorted({last, *(i + max(1, (last - i) >> k) for k in range(1, 12))}, reverse=True)
        for j in tries:
            found = _clear_way(body, at, poses[j], ok)
            if found is not None:
                out += found[0]
                i, at = j, found[1]
                break
        else:
            piece = steps_along(body, [at, poses[i + 1]], ok)
            if piece is None:
                return None
            out += piece
            i, at = i + 1, poses[i + 1]
    return _merged(poses[0], out)


def _merged(start: Pose, steps: list[CarryStep]) -> list[CarryStep]:
    """Turns in place one after another, as one, where they turn the same way and less
    than half a turn in all: the one then sweeps just the floor the two did (turns that
    added past half a turn would go the other way round, over floor never checked)."""
    out: list[CarryStep] = []
    at, turned = start, 0.0  # turned: how far the last kept spin turns, in all
    for step in steps:
        motion, end = step.motion(at)
        if step.kind == "spin" and out and out[-1].kind == "spin":
            angle = motion[2]
            if angle * turned > 0 and abs(turned + angle) < math.pi:
                out[-1], turned = step, turned + angle
                at = end
                continue
        out.append(step)
        turned = motion[2] if step.kind == "spin" else 0.0
        at = end
    return out


def _midpoint(a: Pose, b: Pose) -> Pose:
    return Pose((a.x + b.x) / 2, (a.y + b.y) / 2, a.theta + wrap(b.theta - a.theta) / 2)


def steps_along(
    body: GroupBody, path: list[Pose], ok: Clear, splits: int = SPLITS
) -> list[CarryStep] | None:
    """The steps (per piece of ``path``: one rotation about a point, else a turn in place
    and a line) whose sweeps are all clear, halving a piece at its midpoint where they are
    not; None if a piece halved ``splits`` times is still not clear."""
    out: list[CarryStep] = []
    at = path[0]
    for target in path[1:]:
        pending = [(target, 0)]
        while pending:
            goal, depth = pending.pop()
            done = _clear_way(body, at, goal, ok)
            if done is not None:
                out += done[0]
                at = done[1]
                continue
            if depth >= splits:
                return None
            pending += [(goal, depth + 1), (_midpoint(at, goal), depth + 1)]
    return out


def plan_carry(
    body: GroupBody,
    start: Pose,
    goal: Pose,
    ok: Clearance,
    bounds: tuple[float, float, float, float],
    seed: int = SEED,
    budget_s: float = PLAN_BUDGET_S,
    tries: int = 3,
) -> list[CarryStep] | None:
    """A carry from ``start`` to ``goal`` (spar poses) whose every sweep is clear by ``ok``,
    planned in SE(2) within ``bounds`` (x0, y0, x1, y1; m); None if none was found within
    ``budget_s`` seconds of planning per try. A path whose steps cannot be made clear (it
    grazes something between the states the planner tested) is planned again, with the next
    seed, up to ``tries`` times."""
    for k in range(tries):
        path = _plan_path(body, start, goal, ok, bounds, seed + k, budget_s)
        if path is None:
            return None  # no path at all: another seed will not find one in the budget
        steps = shortcut_steps(body, path, ok)
        if steps is not None:
            return steps
    return None


def _plan_path(
    body: GroupBody,
    start: Pose,
    goal: Pose,
    ok: Clearance,
    bounds: tuple[float, float, float, float],
    seed: int,
    budget_s: float,
) -> list[Pose] | None:
    """OMPL's RRT-Connect in SE(2), then its path simplification: the path's poses."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed)
    space = ob.SE2StateSpace()
    box = ob.RealVectorBounds(2)
    box.setLow(0, bounds[0])
    box.setHigh(0, bounds[2])
    box.setLow(1, bounds[1])
    box.setHigh(1, bounds[3])
    space.setBounds(box)
    # A turn weighed by the group's reach (its farthest point from the spar's centre): a
    # distance in this space is then at least how far any point of the group moves, so
    # the motion checks, every RESOLUTION_M of it, are that far apart on the floor.
    space.setSubspaceWeight(1, body.reach())
    setup = og.SimpleSetup(space)

    def valid(state) -> bool:
        spar, *bases = body.at(Pose(state.getX(), state.getY(), state.getYaw()))
        return ok.each(spar, bases)

    setup.setStateValidityChecker(valid)
    ends = []
    for p in (start, goal):
        s = space.allocState()
        s.setX(p.x)
        s.setY(p.y)
        s.setYaw(wrap(p.theta))
        ends.append(s)
    setup.setStartAndGoalStates(ends[0], ends[1])
    info = setup.getSpaceInformation()
    planner = og.RRTConnect(info)
    planner.setRange(RANGE_M)
    setup.setPlanner(planner)
    setup.setup()  # before the resolution is set: setting up would reset it
    info.setStateValidityCheckingResolution(RESOLUTION_M / space.getMaximumExtent())
    solved = setup.solve(budget_s)
    if not (solved and setup.haveExactSolutionPath()):
        return None
    setup.simplifySolution()
    path = setup.getSolutionPath()
    poses = [
        Pose(path.getState(i).getX(), path.getState(i).getY(), path.getState(i).getYaw())
        for i in range(path.getStateCount())
    ]
    poses[0], poses[-1] = start, goal  # exactly (the planner's copies are rounded)
    return poses


def _ends_joined(room, r: float, a: tuple[float, float], b: tuple[float, float]) -> tuple:
    """``room`` narrowed by ``r``: whether one piece of it lies within ``r`` of both ends,
    and the pieces nearest each end (None: nothing is left)."""
    eroded = room.buffer(-r)
    parts = [p for p in getattr(eroded, "geoms", [eroded]) if not p.is_empty]
    if not parts:
        return False, None, None
    pa = min(parts, key=lambda p: p.distance(Point(a)))
    pb = min(parts, key=lambda p: p.distance(Point(b)))
    near = pa.distance(Point(a)) <= r + 1e-9 and pb.distance(Point(b)) <= r + 1e-9
    return pa is pb and near, pa, pb


def passable(
    room: Polygon | MultiPolygon, width: float, a: tuple[float, float], b: tuple[float, float]
) -> bool:
    """Whether a disc ``width`` across can pass over ``room`` from ``a`` to ``b``: what a
    group ``width`` wide at its narrowest needs at least."""
    return _ends_joined(room, width / 2, a, b)[0]


def narrowest_gap(
    room: Polygon | MultiPolygon, a: tuple[float, float], b: tuple[float, float]
) -> tuple[float, tuple[float, float]]:
    """The widest disc that can pass over ``room`` from ``a`` to ``b`` (its diameter, m) and
    where the floor stops a wider one: the middle of the narrowest gap on the way."""
    x0, y0, x1, y1 = room.bounds
    lo, hi = 0.0, 0.5 * max(x1 - x0, y1 - y0)
    where = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    for _ in range(20):
        mid = (lo + hi) / 2
        joined, pa, pb = _ends_joined(room, mid, a, b)
        if joined:
            lo = mid
            continue
        hi = mid
        if pa is not None and pb is not None and pa is not pb:
            p, q = nearest_points(pa, pb)
            where = ((p.x + q.x) / 2, (p.y + q.y) / 2)
    return 2 * lo, where


def prepare(*shapes) -> None:
    """Prepare shapes asked thousands of times (the planner's validity checks)."""
    for s in shapes:
        shapely.prepare(s)
