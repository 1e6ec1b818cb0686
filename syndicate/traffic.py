"""Traffic: robots' footprints on the floor, and intersections crossed one robot at a time.

The factory's intersections (regions of kind ``intersection``) are managed
explicitly, as the paper left them unimplemented: a robot whose next leg
would bring its base into an intersection first reserves it
(:class:`IntersectionManager`, a postponed TDL command that completes when the
intersection is free, first come first served), and gives it back after the
first leg that ends with its base outside. So two robots are never in one
intersection at once, whatever their routes.

:func:`travel` is the leader's managed route: legs of ``move_to`` spawned on
the robot's own executive (``on=`` the robot), with the reservations in
between.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from shapely.geometry import MultiPolygon, Polygon
from shapely.ops import unary_union

from behaviors.tasks import move_to
from simulator.geometry import Pose, wrap
from simulator.messages import WorldQuery, robot_pose
from simulator.model import RobotKind
from tdl import Continuation, command, goal


def footprint(kind: RobotKind, pose: Pose) -> Polygon | MultiPolygon:
    """A robot's base on the floor at ``pose`` (the union of its footprint shapes)."""
    return unary_union([Polygon([pose.apply(*v) for v in s.vertices()]) for s in kind.footprint])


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


@dataclass
class _Region:
    polygon: Polygon
    holder: str = ""
    queue: deque[tuple[str, Continuation]] = field(default_factory=deque)
    passages: int = 0
    waits: int = 0


class IntersectionManager:
    """Grants each intersection to one robot at a time (first come, first served)."""

    def __init__(self, regions: dict[str, Polygon]) -> None:
        self.regions = {name: _Region(poly) for name, poly in regions.items()}

    def crossed(self, area: Polygon | MultiPolygon) -> list[str]:
        """The intersections that ``area`` (a swept footprint) enters."""
        return [n for n, r in self.regions.items() if r.polygon.intersects(area)]

    def request(self, name: str, robot: str, cont: Continuation) -> None:
        r = self._region(name)
        if r.holder in ("", robot):
            if r.holder != robot:
                r.passages += 1
            r.holder = robot
            cont.complete(name)
        else:
            r.waits += 1
            r.queue.append((robot, cont))

    def release(self, name: str, robot: str) -> None:
        r = self._region(name)
        if r.holder != robot:
            raise ValueError(f"{robot} does not hold {name} (held by {r.holder or 'nobody'})")
        r.holder = ""
        if r.queue:
            nxt, cont = r.queue.popleft()
            r.holder, r.passages = nxt, r.passages + 1
            cont.complete(name)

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
def reserve(ctx, manager: IntersectionManager, name: str, robot: str):
    """Wait until ``robot`` has intersection ``name`` to itself."""
    manager.request(name, robot, ctx.postpone())


@goal
def travel(ctx, manager: IntersectionManager, kind: RobotKind, robot: str, route: list[Pose]):
    """Drive ``robot`` along ``route`` (a ``move_to`` per pose, on the robot's executive),
    reserving each intersection before a leg enters it and freeing it after a leg ends
    outside it. Returns where it ended (sampled from the simulator)."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    here = robot_pose(state, robot)
    held: list[str] = []
    for pose in route:
        for name in manager.crossed(swept(kind, here, pose)):
            if name not in held:
                yield reserve(manager, name, robot)
                held.append(name)
        yield ctx.spawn(move_to(robot, pose.x, pose.y, pose.theta), on=robot)
        here = pose
        end = footprint(kind, here)
        for name in [n for n in held if not manager.regions[n].polygon.intersects(end)]:
            manager.release(name, robot)
            held.remove(name)
    return here
