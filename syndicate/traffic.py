"""Traffic: robots' footprints on the floor, intersections crossed one robot at a time, and
the floor itself held by reservation.

The factory's intersections (regions of kind ``intersection``) are managed
explicitly, as the paper left them unimplemented: a robot whose next leg
would bring its base into an intersection first reserves it
(:class:`IntersectionManager`, a postponed TDL command that completes when the
intersection is free, first come first served), and gives it back after the
first leg that ends with its base outside. So two robots are never in one
intersection at once, whatever their routes.

The floor: every robot holds the floor its base stands on, and before a motion
it reserves the floor the motion sweeps (its base's, and a group's bases
together); a motion whose floor another robot holds waits until it is given
back (:meth:`IntersectionManager.take_floor`, polled on the executive's
clock). So whatever the routes, two bases never meet while both follow
managed motions; a motion that waits longer than :data:`PATIENCE` seconds
fails with :class:`FloorBlocked`, naming who holds the floor and where,
instead of a collision or a silent hang. Held parts are not part of a
robot's floor: a base passes under a carried spar (the collision layers of
:mod:`simulator.world`).

:func:`travel` is the leader's managed route: legs of ``move_to`` spawned on
the robot's own executive (``on=`` the robot), with the reservations in
between.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from behaviors.commands import move_to
from behaviors.plans import differential_route
from simulator.geometry import Pose, wrap
from simulator.messages import WorldQuery, robot_pose
from simulator.model import RobotKind
from tdl import Continuation, TaskException, command, goal

PATIENCE = 300.0  # s (the executive's clock): the longest a motion waits for the floor
POLL = 0.1  # s: how often a waiting motion asks again
TOUCH = 0.001  # m: bases may touch; they must not overlap by more than this


class FloorBlocked(TaskException):
    """A motion waited :data:`PATIENCE` s for floor that other robots hold."""

    robot: str
    holders: str  # who holds it (comma-separated)
    x: float  # m: where (a point of the overlap)
    y: float


def footprint(kind: RobotKind, pose: Pose) -> Polygon | MultiPolygon:
    """A robot's base on the floor at ``pose`` (the union of its footprint shapes)."""
    return placed(_base(kind), pose)


@functools.cache
def _base(kind: RobotKind) -> Polygon | MultiPolygon:
    """A kind's base in its own frame: the union is made once, not at every pose (the
    layout's search places bases tens of thousands of times)."""
    return unary_union([Polygon(s.vertices()) for s in kind.footprint])


def placed(shape: Polygon | MultiPolygon, pose: Pose) -> Polygon | MultiPolygon:
    """``shape``, given in a body frame, at ``pose`` on the floor: each vertex as
    :meth:`Pose.apply` places it, the same arithmetic in the same order."""
    c, s = math.cos(pose.theta), math.sin(pose.theta)

    def move(xy: np.ndarray) -> np.ndarray:
        x, y = xy[:, 0], xy[:, 1]
        return np.column_stack((pose.x + c * x - s * y, pose.y + s * x + c * y))

    return shapely.transform(shape, move)


def swept(kind: RobotKind, start: Pose, end: Pose, turns: int = 6) -> Polygon | MultiPolygon:
    """The floor a ``move_to`` from ``start`` to ``end`` covers: a straight line with the
    heading held (the hull of the two ends), then the turn in place (sampled)."""
    moved = Pose(end.x, end.y, start.theta)
    line = unary_union([footprint(kind, start), footprint(kind, moved)]).convex_hull
    turn = wrap(end.theta - start.theta)
    steps = (
        [
            footprint(kind, Pose(end.x, end.y, start.theta + turn * i / turns))
            for i in range(1, turns + 1)
        ]
        if abs(turn) > 1e-9
        else []
    )
    return unary_union([line, *steps])


def swept_about(
    kind: RobotKind, start: Pose, px: float, py: float, angle: float, samples: int = 12
) -> Polygon | MultiPolygon:
    """The floor a rotation of the robot about (px, py) by ``angle`` covers (the hulls of
    successive sampled footprints)."""
    at = [
        footprint(kind, start.rotated_about(px, py, angle * i / samples))
        for i in range(samples + 1)
    ]
    return unary_union([unary_union([a, b]).convex_hull for a, b in itertools.pairwise(at)])


@dataclass
class _Region:
    polygon: Polygon
    holder: str = ""
    passages: int = 0
    waits: int = 0


class IntersectionManager:
    """Grants intersections to one robot at a time, first come first served; a request
    names every intersection one crossing needs and is granted all of them at once or
    none, so no robot holds one while it waits for another (no deadlock, however many
    intersections a route crosses). Also holds the floor (see the module's docstring)."""

    def __init__(self, regions: dict[str, Polygon]) -> None:
        self.regions = {name: _Region(poly) for name, poly in regions.items()}
        self.queue: deque[tuple[tuple[str, ...], str, Continuation]] = deque()
        self.floor: dict[str, Polygon | MultiPolygon] = {}  # robot -> the floor it holds
        self.floor_waits = 0  # motions that had to wait for the floor

    # ------------------------------------------------------------- the floor

    def stand(self, robot: str, area: Polygon | MultiPolygon) -> None:
        """``robot`` holds ``area`` (where its base stands), and nothing else."""
        self.floor[robot] = area

    def floor_holders(
        self, robots: list[str], area: Polygon | MultiPolygon
    ) -> list[tuple[str, tuple[float, float]]]:
        """The other robots holding floor in ``area``, each with a point of the overlap."""
        core = area.buffer(-TOUCH)
        out = []
        for name, held in sorted(self.floor.items()):
            if name not in robots and held.intersects(core):
                p = held.intersection(core).representative_point()
                out.append((name, (p.x, p.y)))
        return out

    def take_floor(
        self, robots: list[str], area: Polygon | MultiPolygon
    ) -> list[tuple[str, tuple[float, float]]]:
        """Reserve ``area`` for ``robots`` (one robot, or a group moving together) if no
        other robot holds any of it; otherwise change nothing. Returns who holds it."""
        holders = self.floor_holders(robots, area)
        if not holders:
            for r in robots:
                self.floor[r] = area
        return holders

    def crossed(self, area: Polygon | MultiPolygon) -> list[str]:
        """The intersections that ``area`` (a swept footprint) enters."""
        return [n for n, r in self.regions.items() if r.polygon.intersects(area)]

    def request(self, names: str | list[str], robot: str, cont: Continuation) -> None:
        """Complete ``cont`` once ``robot`` holds every one of ``names`` (all at once)."""
        wanted = (names,) if isinstance(names, str) else tuple(names)
        regions = [self._region(n) for n in wanted]
        if all(r.holder in ("", robot) for r in regions):
            self._grant(wanted, robot, cont)
            return
        for r in regions:
            if r.holder not in ("", robot):
                r.waits += 1
        self.queue.append((wanted, robot, cont))

    def _grant(self, names: tuple[str, ...], robot: str, cont: Continuation) -> None:
        for n in names:
            r = self.regions[n]
            if r.holder != robot:
                r.passages += 1
            r.holder = robot
        cont.complete(list(names))

    def release(self, name: str, robot: str) -> None:
        r = self._region(name)
        if r.holder != robot:
            raise ValueError(f"{robot} does not hold {name} (held by {r.holder or 'nobody'})")
        r.holder = ""
        # Serve the waiting requests in order, each one whose intersections are all free.
        waiting, self.queue = self.queue, deque()
        for names, who, cont in waiting:
            if all(self.regions[n].holder in ("", who) for n in names):
                self._grant(names, who, cont)
            else:
                self.queue.append((names, who, cont))

    def stats(self) -> dict[str, dict[str, int]]:
        return {n: {"passages": r.passages, "waits": r.waits} for n, r in self.regions.items()}

    def _region(self, name: str) -> _Region:
        try:
            return self.regions[name]
        except KeyError:
            raise KeyError(
                f"no intersection {name!r} (intersections: {', '.join(sorted(self.regions))})"
            ) from None


@command
def reserve(ctx, manager: IntersectionManager, names: str | list[str], robot: str):
    """Wait until ``robot`` has intersections ``names`` (one, or a list) to itself."""
    manager.request(names, robot, ctx.postpone())


def wait_for_floor(ctx, manager: IntersectionManager, robots: list[str], area):
    """Wait (in a goal's body: ``yield from``) until ``robots`` hold ``area``.

    Raises:
        FloorBlocked: still held by others after :data:`PATIENCE` seconds.
    """
    holders = manager.take_floor(robots, area)
    if not holders:
        return
    manager.floor_waits += 1
    deadline = ctx.now() + PATIENCE
    while holders:
        if ctx.now() > deadline:
            who = ", ".join(n for n, _ in holders)
            raise FloorBlocked(robots[0], who, *holders[0][1])
        yield ctx.sleep(POLL)
        holders = manager.take_floor(robots, area)


@goal
def travel(ctx, manager: IntersectionManager, kind: RobotKind, robot: str, route: list[Pose]):
    """Drive ``robot`` along ``route`` (a ``move_to`` per pose, on the robot's executive),
    reserving each intersection before a leg enters it and freeing it after a leg ends
    outside it, and the floor each leg sweeps before it starts (see the module's
    docstring). Returns where it ended (as commanded)."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    here = robot_pose(state, robot)
    if kind.drive == "differential":  # each leg a turn, or a line along its heading
        route = feasible_route(here, route)
    legs, at = [], here
    for pose in route:
        area = swept(kind, at, pose)
        outside = not manager.crossed(footprint(kind, pose))
        legs.append((pose, area, manager.crossed(area), outside))
        at = pose
    held: list[str] = []
    crossing: list[str] = []  # what the crossing under way still needs
    for i, (pose, area, names, _) in enumerate(legs):
        if any(n not in held for n in names):
            if not held:
                # Entering a crossing: every intersection it touches until the robot
                # stands outside them all again, reserved at once.
                crossing = []
                for _, _, more, out in legs[i:]:
                    crossing += [n for n in more if n not in crossing]
                    if out:
                        break
            need = [n for n in (crossing or names) if n not in held]
            need += [n for n in names if n not in held and n not in need]
            yield reserve(manager, need, robot)
            held += need
        yield from wait_for_floor(ctx, manager, [robot], area)
        yield ctx.spawn(move_to(robot, pose.x, pose.y, pose.theta), on=robot)
        here = pose
        end = footprint(kind, here)
        manager.stand(robot, end)
        later = {n for _, _, more, _ in legs[i + 1 :] for n in more} if not legs[i][3] else set()
        for name in [
            n
            for n in held
            if not manager.regions[n].polygon.intersects(end) and not (n in crossing and n in later)
        ]:
            manager.release(name, robot)
            held.remove(name)
        if not held:
            crossing = []
    return here


def feasible_route(start: Pose, route: list[Pose]) -> list[Pose]:
    """``route`` from ``start`` as a differential base drives it: each taxi-cab leg as a
    turn to face along its line, the line, and the turn to its heading
    (:func:`behaviors.plans.differential_route`)."""
    out: list[Pose] = []
    at = start
    for pose in route:
        out += differential_route(at, pose)
        at = pose
    return out


@goal
def occupy(
    ctx,
    manager: IntersectionManager,
    kinds: dict[str, RobotKind],
    robots: list[str],
    area,
    call,
    on: str = "",
):
    """Run ``call`` (a motion of ``robots``, spawned ``on`` a robot's executive, or here)
    once they hold the floor ``area`` it sweeps; then each holds where it ended (sampled
    from the simulator). Returns the call's result."""
    yield from wait_for_floor(ctx, manager, robots, area)
    result = yield (ctx.spawn(call, on=on) if on else call)
    state = yield ctx.query(WorldQuery(), to="simulator")
    for r in robots:
        manager.stand(r, footprint(kinds[r], robot_pose(state, r)))
    return result
