"""The simulated world: robots and parts as pymunk shapes, grabbing, lifts, contacts, collisions.

Motion is not pymunk's: each robot's pose comes from its pose source (by
default the exact integral of its commanded body twist, see
:mod:`simulator.geometry`), and held parts move rigidly with their holders.
pymunk holds the shapes and answers the overlap queries, with collision
layers as shape filters:

==============  ==========================================  ===============================
layer           what                                        touches
==============  ==========================================  ===============================
base            robot bases                                 bases, parts on the floor
floor part      parts nobody holds                          bases, held parts
held part       parts being carried                         parts, raised tooling
raised tooling  grippers, fingers with the lift up          held and placed parts
lowered         fingers with the lift down, the catcher's   nothing (passes under spars,
                arm (over the parts)                        over the posts)
placed part     at height: on a rack, or set down by a      raised tooling, sensors
                lowered lift (a rib in the ladder)
sensor          the rib-catcher's target                    parts (contact events, not
                                                            collisions)
==============  ==========================================  ===============================

A robot and the part it holds never collide; pairs can also be declared as
intended (:meth:`World.allow_contact`, e.g. a rib against its post). Every
other new overlap is a collision event: who, and where.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

import pymunk
from pymunk.autogeometry import convex_decomposition
from shapely.geometry import Polygon

from simulator.geometry import Pose, integrate
from simulator.guard import CommandGuard
from simulator.model import ObstacleSpec, PartSpec, RobotKind, RobotSpec, Scenario, Shape

BASE, FLOOR_PART, HELD_PART, TOOLING, SENSOR, PLACED, OBSTACLE = 1, 2, 4, 8, 16, 32, 64
_MASKS = {  # an obstacle stands floor to ceiling: bases, carried parts and tooling hit it
    BASE: BASE | FLOOR_PART | OBSTACLE,
    FLOOR_PART: BASE | HELD_PART | SENSOR,
    HELD_PART: FLOOR_PART | HELD_PART | TOOLING | SENSOR | OBSTACLE,
    TOOLING: HELD_PART | PLACED | OBSTACLE,
    SENSOR: FLOOR_PART | HELD_PART | PLACED,
    PLACED: TOOLING | SENSOR,
    OBSTACLE: BASE | HELD_PART | TOOLING,
}
_LOWERED = pymunk.ShapeFilter(categories=0, mask=0)


def _filter(layer: int) -> pymunk.ShapeFilter:
    return pymunk.ShapeFilter(categories=layer, mask=_MASKS[layer])


class PoseSource(Protocol):
    """Where a simulated robot's pose comes from (pluggable: see the real/sim switch)."""

    def advance(self, robot: SimRobot, dt: float) -> Pose: ...


class CommandedVelocity:
    """The default source: the exact integral of the robot's commanded body twist."""

    def advance(self, robot: SimRobot, dt: float) -> Pose:
        vx, vy, w = robot.twist
        return integrate(robot.pose, vx, vy, w, dt)


@dataclass(eq=False)
class SimRobot:
    name: str
    kind: RobotKind
    pose: Pose
    body: pymunk.Body
    bases: list[pymunk.Shape]
    tooling: list[pymunk.Shape]
    twist: tuple[float, float, float] = (0.0, 0.0, 0.0)
    command_step: int = -1
    lift_up: bool = True
    holding: list[str] = field(default_factory=list)
    source: PoseSource = field(default_factory=CommandedVelocity)


@dataclass(eq=False)
class SimPart:
    name: str
    kind: str
    spec: PartSpec
    pose: Pose
    body: pymunk.Body
    shapes: list[pymunk.Shape]
    holders: dict[str, Pose] = field(default_factory=dict)  # robot -> part pose in its frame
    disagreement: float = 0.0  # m: largest spread of the poses its holders imply, now
    max_disagreement: float = 0.0
    # The holders' pairwise distances when the group formed, and the largest change since:
    # how rigid the formation carrying this part stayed.
    spacing: dict[tuple[str, str], float] = field(default_factory=dict)
    max_formation_deviation: float = 0.0


@dataclass(frozen=True)
class Collision:
    """An unintended contact: two bodies' names and a point (m)."""

    a: str
    b: str
    x: float
    y: float


@dataclass(frozen=True)
class Contact:
    """A sensor touching a part (``touching``) or leaving it."""

    robot: str
    part: str
    x: float
    y: float
    touching: bool


class World:
    """The world of a scenario, advanced step by step."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.space = pymunk.Space()
        self.time = 0.0
        self.steps = 0
        self.robots: dict[str, SimRobot] = {}
        self.parts: dict[str, SimPart] = {}
        self._owner: dict[pymunk.Shape, str] = {}
        # What each shape's last overlap query found (the shape hit, the first contact
        # point), and the shapes moved or re-layered since: only those, and the shapes
        # they may now touch or touched, are asked again (see _overlaps).
        self._hits: dict[pymunk.Shape, list[tuple[pymunk.Shape, tuple[float, float]]]] = {}
        self._changed: set[pymunk.Shape] = set()
        self._at: dict[pymunk.Body, Pose] = {}
        self._filters: dict[pymunk.Shape, pymunk.ShapeFilter] = {}  # as set, read faster
        self._allowed: set[frozenset[str]] = set()
        self._touching: dict[frozenset[str], tuple[float, float]] = {}
        self._sensing: set[tuple[str, str]] = set()
        self.collisions: list[Collision] = []
        # What bounds the commands (simulator.guard): none for a world a script drives.
        self.guard: CommandGuard | None = None
        for r in scenario.robots:
            self._add_robot(r)
        for p in scenario.parts:
            self._add_part(p)
        for o in scenario.obstacles:
            self._add_obstacle(o)
        self._touching = self._overlaps()[0]  # what overlaps at the start is not news

    # ----------------------------------------------------------- building

    def _shape(self, body: pymunk.Body, s: Shape) -> pymunk.Shape:
        if s.kind == "circle":
            shape = pymunk.Circle(body, s.radius, s.center)
        else:
            shape = pymunk.Poly(body, s.vertices())
        self.space.add(shape)
        return shape

    def _place(self, body: pymunk.Body, pose: Pose) -> None:
        if self._at.get(body) == pose:
            return  # reindexing an unmoved body changes nothing in pymunk's tree either
        self._at[body] = pose
        body.position = (pose.x, pose.y)
        body.angle = pose.theta
        self.space.reindex_shapes_for_body(body)
        self._changed.update(body.shapes)

    def _layer(self, shape: pymunk.Shape, layer: pymunk.ShapeFilter) -> None:
        shape.filter = self._filters[shape] = layer
        self._changed.add(shape)

    def _add_robot(self, spec: RobotSpec) -> None:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.space.add(body)
        bases = [self._shape(body, s) for s in spec.kind.footprint]
        tooling = [self._shape(body, s) for s in (*spec.kind.arm, spec.kind.tool)]
        robot = SimRobot(spec.name, spec.kind, spec.pose, body, bases, tooling)
        for s in bases:
            self._layer(s, _filter(BASE))
            self._owner[s] = spec.name
        for s in tooling:
            self._owner[s] = spec.name
        self.robots[spec.name] = robot
        self._set_tooling_layer(robot)
        self._place(body, spec.pose)

    def _add_part(self, spec: PartSpec) -> None:
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.space.add(body)
        shapes = [self._shape(body, s) for s in spec.shapes]
        for s in shapes:
            self._layer(s, _filter(PLACED if spec.placed else FLOOR_PART))
            self._owner[s] = spec.name
        self.parts[spec.name] = SimPart(spec.name, spec.kind, spec, spec.pose, body, shapes)
        self._place(body, spec.pose)

    def _add_obstacle(self, spec: ObstacleSpec) -> None:
        """A static body of convex pieces (pymunk's polygons are convex; a wall that turns
        a corner is split)."""
        body = self.space.static_body
        ring = Polygon(spec.vertices).exterior
        pts = list(ring.coords if ring.is_ccw else reversed(ring.coords))  # closed, CCW
        for piece in convex_decomposition(pts, 0.0):
            shape = pymunk.Poly(body, [tuple(v) for v in piece[:-1]])
            self.space.add(shape)
            self._layer(shape, _filter(OBSTACLE))
            self._owner[shape] = spec.name

    def _set_tooling_layer(self, robot: SimRobot) -> None:
        if robot.kind.tooling == "target":
            # The arm reaches over the parts; only the target at its end comes down to
            # the posts, as a contact sensor.
            for s in robot.tooling[:-1]:
                self._layer(s, _LOWERED)
            self._layer(robot.tooling[-1], _filter(SENSOR))
            return
        layer = _LOWERED if robot.kind.lift and not robot.lift_up else _filter(TOOLING)
        for s in robot.tooling:
            self._layer(s, layer)

    # ------------------------------------------------------------ commands

    def command(
        self, robot: str, vx: float, vy: float, omega: float, step: int = -1, sender: str = ""
    ) -> bool:
        """Set a robot's body twist (m/s, m/s, rad/s), held until the next command.

        With a :attr:`guard` (the simulator's process sets one), the twist is bounded by
        the robot's kind and stops when stale (:mod:`simulator.guard`); False when the
        guard refuses it (not finite, or far beyond the limits). Without, a script's twist
        is applied as it is.
        """
        r = self._robot(robot)
        r.command_step = step
        if self.guard is None:
            r.twist = (vx, vy, omega)
            return True
        return self.guard.command(r, (vx, vy, omega), self.time, sender)

    def stop(self, robot: str) -> None:
        """Stop a robot now, whatever it was told (a switch, a loss)."""
        r = self._robot(robot)
        if self.guard is not None:
            self.guard.stop(r)
        r.twist = (0.0, 0.0, 0.0)

    def groups(self) -> list[set[str]]:
        """The robots that hold a part together (two or more), as disjoint sets."""
        out: list[set[str]] = []
        for p in self.parts.values():
            if len(p.holders) < 2:
                continue
            g = set(p.holders)
            for other in [o for o in out if o & g]:
                out.remove(other)
                g |= other
            out.append(g)
        return out

    def held(self, robot: str) -> bool:
        """Whether the guard holds ``robot`` still now (stale, or its group held)."""
        return self.guard is not None and robot in self.guard.held

    def _robot(self, name: str) -> SimRobot:
        try:
            return self.robots[name]
        except KeyError:
            raise KeyError(
                f"no robot {name!r} in the world (robots: {', '.join(sorted(self.robots))})"
            ) from None

    def tool_polygon(self, robot: str) -> Polygon:
        """The robot's tool (what it grabs with) in the world frame, as a shapely polygon."""
        r = self._robot(robot)
        return Polygon([r.pose.apply(*v) for v in r.kind.tool.vertices()])

    def part_polygon(self, part: str) -> Polygon:
        p = self.parts[part]
        polys = [Polygon([p.pose.apply(*v) for v in s.vertices()]) for s in p.spec.shapes]
        out = polys[0]
        for q in polys[1:]:
            out = out.union(q)
        return out

    def can_grab(self, robot: str, part: str) -> tuple[bool, str, str]:
        """Whether ``robot``'s tool touches ``part`` (as :meth:`grab` would, taking nothing)."""
        if part not in self.parts:
            return False, part, f"no part named {part!r}"
        tool, poly = self.tool_polygon(robot), self.part_polygon(part)
        if tool.intersects(poly):
            return True, part, ""
        return (
            False,
            part,
            (
                f"the tool of {robot} does not touch {part} "
                f"(gap {tool.distance(poly) * 1000:.0f} mm)"
            ),
        )

    def grab(self, robot: str, part: str | None = None) -> tuple[bool, str, str]:
        """Pick up ``part`` (or any part) if it intersects the robot's tool.

        The part's pose relative to the robot is taken now (re-anchored at every
        grab, the paper's defense against stale positions). Several robots may
        hold one part.

        Returns:
            (ok, part name, reason if not ok).
        """
        r = self._robot(robot)
        tool = self.tool_polygon(robot)
        candidates = [part] if part else sorted(self.parts)
        if part and part not in self.parts:
            return False, part, f"no part named {part!r}"
        best: tuple[float, str] | None = None
        for name in candidates:
            poly = self.part_polygon(name)
            if tool.intersects(poly):
                p = self.parts[name]
                p.holders[robot] = r.pose.relative(p.pose)
                self._respace(p)
                if name not in r.holding:
                    r.holding.append(name)
                for s in p.shapes:
                    self._layer(s, _filter(HELD_PART))
                return True, name, ""
            gap = tool.distance(poly)
            if best is None or gap < best[0]:
                best = (gap, name)
        if part:
            return (
                False,
                part,
                (
                    f"the tool of {robot} does not touch {part} (gap {best[0] * 1000:.0f} mm)"
                    if best
                    else ""
                ),
            )
        where = f"; nearest is {best[1]} at {best[0] * 1000:.0f} mm" if best else ""
        return False, "", f"no part under the tool of {robot}{where}"

    def release(self, robot: str, part: str | None = None, placed: bool = False) -> list[str]:
        """Let go of ``part`` (or everything held); returns what was released.

        A released part lies on the floor, unless ``placed`` (set down at height,
        as a lowered lift does: bases then pass under it).
        """
        r = self._robot(robot)
        names = [part] if part else list(r.holding)
        released = []
        for name in names:
            if name in r.holding:
                r.holding.remove(name)
                p = self.parts[name]
                p.holders.pop(robot, None)
                self._respace(p)
                if not p.holders:
                    for s in p.shapes:
                        self._layer(s, _filter(PLACED if placed else FLOOR_PART))
                released.append(name)
        return released

    def _respace(self, p: SimPart) -> None:
        names = sorted(p.holders)
        p.spacing = {
            (a, b): self.robots[a].pose.distance(self.robots[b].pose)
            for i, a in enumerate(names)
            for b in names[i + 1 :]
        }

    def set_lift(self, robot: str, up: bool) -> None:
        """Raise or lower a robot's lift. Lowering sets down what it holds (it stays where it is).

        Raises:
            ValueError: the robot has no lift.
        """
        r = self._robot(robot)
        if not r.kind.lift:
            raise ValueError(f"{robot} ({r.kind.name}) has no lift")
        if not up:
            self.release(robot, placed=True)
        r.lift_up = up
        self._set_tooling_layer(r)

    def allow_contact(self, a: str, b: str, allowed: bool = True) -> None:
        """Declare contact between ``a`` and ``b`` intended (or not any more)."""
        pair = frozenset((a, b))
        (self._allowed.add if allowed else self._allowed.discard)(pair)

    # ------------------------------------------------------------ stepping

    def advance(self, dt: float) -> tuple[list[Collision], list[Contact]]:
        """Move everything ``dt`` seconds on; return the new collisions and sensor contacts."""
        if self.guard is not None:
            external = {
                n for n, r in self.robots.items() if not isinstance(r.source, CommandedVelocity)
            }
            self.guard.apply(self.robots, self.groups(), self.time, dt, external)
        for r in self.robots.values():
            r.pose = r.source.advance(r, dt)
            self._place(r.body, r.pose)
        for p in self.parts.values():
            if p.holders:
                implied = [self.robots[h].pose.compose(g) for h, g in p.holders.items()]
                p.pose = implied[0]
                p.disagreement = max(p.pose.distance(q) for q in implied)
                p.max_disagreement = max(p.max_disagreement, p.disagreement)
                for (a, b), d0 in p.spacing.items():
                    dev = abs(self.robots[a].pose.distance(self.robots[b].pose) - d0)
                    p.max_formation_deviation = max(p.max_formation_deviation, dev)
                self._place(p.body, p.pose)
        self.time += dt
        self.steps += 1
        touching, sensing = self._overlaps()
        new = [
            Collision(*sorted(pair), *pt)
            for pair, pt in touching.items()
            if pair not in self._touching
        ]
        new.sort(key=lambda c: (c.a, c.b))
        self._touching = touching
        contacts = [
            Contact(r, p, *pt, True)
            for (r, p), pt in sorted(sensing.items())
            if (r, p) not in self._sensing
        ]
        contacts += [
            Contact(r, p, 0.0, 0.0, False)
            for r, p in sorted(self._sensing)
            if (r, p) not in sensing
        ]
        self._sensing = set(sensing)
        self.collisions.extend(new)
        return new, contacts

    def _overlaps(
        self,
    ) -> tuple[
        dict[frozenset[str], tuple[float, float]], dict[tuple[str, str], tuple[float, float]]
    ]:
        touching: dict[frozenset[str], tuple[float, float]] = {}
        sensing: dict[tuple[str, str], tuple[float, float]] = {}
        changed, filters = self._changed, self._filters
        # A shape can only newly overlap a changed one whose bounding box meets its own.
        near: set[pymunk.Shape] = set()
        for x in changed:
            if filters[x].categories:
                near.update(self.space.bb_query(x.bb, filters[x]))
        for shape, owner in self._owner.items():
            categories = filters[shape].categories
            if categories == 0:
                continue
            cached = self._hits.get(shape)
            if (
                cached is None
                or not cached[1]
                or shape in changed
                or shape in near
                or any(h in changed for h, _ in cached[0])
            ):
                cached = self._hits[shape] = self._query(shape, owner)
            for other_shape, pt in cached[0]:
                other = self._owner[other_shape]
                if categories == SENSOR:
                    sensing.setdefault((owner, other), pt)
                    continue
                if filters[other_shape].categories == SENSOR:
                    continue
                pair = frozenset((owner, other))
                if pair in self._allowed or self._holds(owner, other):
                    continue
                touching.setdefault(pair, pt)
        self._changed.clear()
        return touching, sensing

    def _query(
        self, shape: pymunk.Shape, owner: str
    ) -> tuple[list[tuple[pymunk.Shape, tuple[float, float]]], bool]:
        """What ``shape`` overlaps now (other owners' shapes, each with its first contact
        point, in pymunk's order), and whether that may be kept while nothing near moves:
        only if no two of them have one owner, since which of two comes first (whose point
        is reported) follows pymunk's tree, which other shapes' moves rearrange."""
        hits = []
        for hit in self.space.shape_query(shape):
            other = self._owner.get(hit.shape)
            if other is None or other == owner:
                continue
            pts = hit.contact_point_set.points
            hits.append((hit.shape, (pts[0].point_a.x, pts[0].point_a.y) if pts else (0.0, 0.0)))
        owners = {self._owner[h] for h, _ in hits}
        return hits, len(owners) == len(hits)

    def _holds(self, a: str, b: str) -> bool:
        """Whether one of a, b is a robot holding the other, or both hold the same part."""
        ra, rb = self.robots.get(a), self.robots.get(b)
        return (ra is not None and b in ra.holding) or (rb is not None and a in rb.holding)

    # ------------------------------------------------------------ reading

    def poses(self) -> Iterable[tuple[str, Pose]]:
        return ((n, r.pose) for n, r in self.robots.items())

    def max_formation_deviation(self) -> float:
        """The largest change of a pairwise distance between robots holding one part (m)."""
        return max((p.max_formation_deviation for p in self.parts.values()), default=0.0)

    def max_disagreement(self) -> float:
        """The largest spread between the part poses its holders imply, over the run (m)."""
        return max((p.max_disagreement for p in self.parts.values()), default=0.0)


def degrees(rad: float) -> float:
    return math.degrees(rad)
