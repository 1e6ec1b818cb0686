"""The simulator's data: robot kinds, parts and scenarios, loaded from JSON files and validated.

Every quantity's unit is in its key (``max_speed_m_s``, ``theta_deg``...).
Loading checks every field once; an error names the file and the field::

    DataError: scenario.json: robots[2].pose.theta_deg: expected a number, got 'north'

In memory everything is SI with radians.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from simulator.geometry import Pose


class DataError(ValueError):
    """A data file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class Shape:
    """A box (``size``: along x, along y), a circle or a polygon, in a body frame."""

    kind: str  # box | circle | polygon
    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    points: tuple[tuple[float, float], ...] = ()

    def vertices(self) -> list[tuple[float, float]]:
        """The outline in the body frame (a circle as a 24-gon)."""
        cx, cy = self.center
        if self.kind == "box":
            w, h = self.size[0] / 2, self.size[1] / 2
            return [(cx - w, cy - h), (cx + w, cy - h), (cx + w, cy + h), (cx - w, cy + h)]
        if self.kind == "circle":
            return [
                (
                    cx + self.radius * math.cos(2 * math.pi * i / 24),
                    cy + self.radius * math.sin(2 * math.pi * i / 24),
                )
                for i in range(24)
            ]
        return list(self.points)


@dataclass(frozen=True)
class RobotKind:
    """What a kind of robot is: limits, footprint and tooling."""

    name: str
    max_speed: float  # m/s
    max_accel: float  # m/s^2
    max_turn_rate: float  # rad/s
    max_turn_accel: float  # rad/s^2
    footprint: tuple[Shape, ...]
    tool: Shape
    tooling: str
    lift: bool
    arm: tuple[Shape, ...] = ()
    description: str = ""
    # "omni": any body twist; "differential": along its heading and turning only (no
    # sideways motion: a TurtleBot, a Create 3, most AMRs).
    drive: str = "omni"


@dataclass(frozen=True)
class RobotSpec:
    name: str
    kind: RobotKind
    pose: Pose


@dataclass(frozen=True)
class PartSpec:
    """A part: its shapes in its own frame, its pose, and its kind (spar, rib, post...)."""

    name: str
    kind: str
    shapes: tuple[Shape, ...]
    pose: Pose
    placed: bool = False  # at height (on a rack, in the ladder): bases pass under it


@dataclass(frozen=True)
class ObstacleSpec:
    """A pillar, rack or wall: a polygon of the floor (m, world frame) that bases, carried
    parts and tooling collide with."""

    name: str
    vertices: tuple[tuple[float, float], ...]


@dataclass
class Scenario:
    """A world to simulate: robots, parts, obstacles, and the run's settings."""

    robots: list[RobotSpec]
    parts: list[PartSpec] = field(default_factory=list)
    obstacles: list[ObstacleSpec] = field(default_factory=list)
    step: float = 0.02  # s: the control period, one lockstep step
    pose_rate: float = 50.0  # Hz: how often poses are published in realtime mode
    source: str = "<memory>"


class Reader:
    """Walks a JSON document, checking fields and naming them in errors (reused by the
    system's own data files: the wing ladder, the factory floor, the roster)."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, what: str, got: Any) -> DataError:
        return DataError(f"{self.source}: {where}: expected {what}, got {got!r:.60}")

    def get(self, obj: Any, key: str, where: str, default: Any = ...) -> Any:
        if not isinstance(obj, dict):
            raise self.fail(where, "an object", obj)
        if key not in obj:
            if default is ...:
                raise DataError(f"{self.source}: {where}.{key}: missing")
            return default
        return obj[key]

    def number(
        self, obj: Any, key: str, where: str, *, positive: bool = False, default: Any = ...
    ) -> float:
        v = self.get(obj, key, where, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(f"{where}.{key}", "a number", v)
        if positive and v <= 0:
            raise self.fail(f"{where}.{key}", "a number > 0", v)
        return float(v)

    def pair(
        self, obj: Any, key: str, where: str, *, positive: bool = False
    ) -> tuple[float, float]:
        v = self.get(obj, key, where)
        ok = (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        )
        if not ok or (positive and min(v) <= 0):
            raise self.fail(f"{where}.{key}", "[number, number]" + (" > 0" if positive else ""), v)
        return float(v[0]), float(v[1])

    def text(self, obj: Any, key: str, where: str, default: Any = ...) -> str:
        v = self.get(obj, key, where, default)
        if not isinstance(v, str) or not v:
            raise self.fail(f"{where}.{key}", "a non-empty string", v)
        return v

    def flag(self, obj: Any, key: str, where: str, default: bool = False) -> bool:
        v = self.get(obj, key, where, default)
        if not isinstance(v, bool):
            raise self.fail(f"{where}.{key}", "true or false", v)
        return v

    def shape(self, obj: Any, where: str) -> Shape:
        if not isinstance(obj, dict) or len(obj) != 1:
            raise self.fail(where, 'one of {"box": ...}, {"circle": ...}, {"polygon": ...}', obj)
        ((kind, body),) = obj.items()
        w = f"{where}.{kind}"
        if kind in SHAPE_KEYS:
            self.keys(body, w, SHAPE_KEYS[kind])
        if kind == "box":
            return Shape(
                "box",
                self.pair(body, "center_m", w),
                size=self.pair(body, "size_m", w, positive=True),
            )
        if kind == "circle":
            return Shape(
                "circle",
                self.pair(body, "center_m", w),
                radius=self.number(body, "radius_m", w, positive=True),
            )
        if kind == "polygon":
            pts = self.get(body, "points_m", w)
            if not isinstance(pts, list) or len(pts) < 3:
                raise self.fail(f"{w}.points_m", "a list of at least 3 [x, y] points", pts)
            points = tuple(
                self.pair({"p": p}, "p", f"{w}.points_m[{i}]") for i, p in enumerate(pts)
            )
            return Shape("polygon", points=points)
        raise self.fail(where, "a box, a circle or a polygon", kind)

    def shapes(self, obj: Any, key: str, where: str, default: Any = ...) -> tuple[Shape, ...]:
        v = self.get(obj, key, where, default)
        if not isinstance(v, list) or not v:
            raise self.fail(f"{where}.{key}", "a non-empty list of shapes", v)
        return tuple(self.shape(s, f"{where}.{key}[{i}]") for i, s in enumerate(v))

    def keys(self, obj: Any, where: str, allowed: set[str] | tuple[str, ...]) -> None:
        """Refuse a key that is not one of ``allowed`` (a typo would be ignored silently),
        suggesting the nearest known one."""
        if not isinstance(obj, dict):
            raise self.fail(where, "an object", obj)
        for key in obj:
            if key not in allowed:
                near = difflib.get_close_matches(str(key), [str(a) for a in allowed], 1, 0.5)
                hint = (
                    f"did you mean {near[0]!r}?" if near else f"known: {', '.join(sorted(allowed))}"
                )
                raise DataError(f"{self.source}: {where}.{key}: unknown key ({hint})")

    def items(self, obj: Any, key: str, where: str, default: Any = ...) -> list:
        """A list field (``null`` or another type is an error naming the field)."""
        v = self.get(obj, key, where, default)
        if not isinstance(v, list):
            raise self.fail(f"{where}.{key}", "a list", v)
        return v

    def mapping(self, obj: Any, key: str, where: str, default: Any = ...) -> dict:
        """An object field (``null`` or another type is an error naming the field)."""
        v = self.get(obj, key, where, default)
        if not isinstance(v, dict):
            raise self.fail(f"{where}.{key}", "an object", v)
        return v

    def integer(
        self, obj: Any, key: str, where: str, minimum: int = 0, maximum: int = 10**6
    ) -> int:
        """A whole number in [minimum, maximum] (2.7 is not 2: it is an error)."""
        v = self.get(obj, key, where)
        if isinstance(v, bool) or not isinstance(v, int | float) or v != int(v):
            raise self.fail(f"{where}.{key}", "a whole number", v)
        if not minimum <= v <= maximum:
            raise self.fail(f"{where}.{key}", f"a whole number from {minimum} to {maximum}", v)
        return int(v)

    def bounded(
        self,
        obj: Any,
        key: str,
        where: str,
        limit: float,
        *,
        positive: bool = False,
        default: Any = ...,
    ) -> float:
        """A number whose magnitude is at most ``limit`` (a plausibility bound, in the
        field's own unit)."""
        v = self.number(obj, key, where, positive=positive, default=default)
        if abs(v) > limit:
            raise self.fail(f"{where}.{key}", f"a number within +-{limit:g} (implausible)", v)
        return v

    def pose(self, obj: Any, where: str, limit: float = 1e4) -> Pose:
        """A pose ``{x_m, y_m, theta_deg}``: angles in degrees in every file (the API takes
        radians); a coordinate beyond ``limit`` m is implausible."""
        self.keys(obj, where, ("x_m", "y_m", "theta_deg"))
        return Pose(
            self.bounded(obj, "x_m", where, limit),
            self.bounded(obj, "y_m", where, limit),
            math.radians(self.bounded(obj, "theta_deg", where, 1e4, default=0.0)),
        )


def load_json(path: Path) -> Any:
    """A JSON file's document; :class:`DataError` naming the file if it cannot be read."""
    try:
        return json.loads(path.read_text())
    except OSError as exc:
        raise DataError(f"{path}: cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: not JSON: {exc.msg} at line {exc.lineno}") from None


SHAPE_KEYS = {
    "box": ("center_m", "size_m"),
    "circle": ("center_m", "radius_m"),
    "polygon": ("points_m",),
}
KIND_KEYS = (
    "description",
    "max_speed_m_s",
    "max_accel_m_s2",
    "max_turn_rate_deg_s",
    "max_turn_accel_deg_s2",
    "footprint",
    "tool",
    "tooling",
    "lift",
    "arm",
    "drive",
)
DRIVES = ("omni", "differential")  # a kind's kinematics


def load_kinds(path: str | Path | None = None) -> dict[str, RobotKind]:
    """Robot kinds from a file (default: the package's ``data/robots.json``)."""
    if path is None:
        path = Path(str(resources.files("simulator") / "data" / "robots.json"))
    path = Path(path)
    doc = load_json(path)
    r = Reader(str(path))
    r.keys(doc, "document", ("units", "description", "kinds"))
    kinds_doc = r.get(doc, "kinds", "document")
    if not isinstance(kinds_doc, dict) or not kinds_doc:
        raise r.fail("kinds", "an object of kinds", kinds_doc)
    kinds = {}
    for name, k in kinds_doc.items():
        w = f"kinds.{name}"
        r.keys(k, w, KIND_KEYS)
        kinds[name] = RobotKind(
            name=name,
            max_speed=r.number(k, "max_speed_m_s", w, positive=True),
            max_accel=r.number(k, "max_accel_m_s2", w, positive=True),
            max_turn_rate=math.radians(r.number(k, "max_turn_rate_deg_s", w, positive=True)),
            max_turn_accel=math.radians(r.number(k, "max_turn_accel_deg_s2", w, positive=True)),
            footprint=r.shapes(k, "footprint", w),
            tool=r.shape(r.get(k, "tool", w), f"{w}.tool"),
            tooling=r.text(k, "tooling", w),
            lift=r.flag(k, "lift", w, False),
            arm=r.shapes(k, "arm", w) if "arm" in k else (),
            description=r.get(k, "description", w, ""),
            drive=_drive(r, k, w),
        )
    return kinds


def _drive(r: Reader, k: Any, where: str) -> str:
    drive = r.text(k, "drive", where, "omni")
    if drive not in DRIVES:
        raise r.fail(f"{where}.drive", f"one of {', '.join(DRIVES)}", drive)
    return drive


def parse_scenario(
    doc: Any, source: str = "<memory>", kinds: dict[str, RobotKind] | None = None
) -> Scenario:
    """A scenario from a JSON document (already parsed): see :func:`load_scenario`."""
    kinds = kinds if kinds is not None else load_kinds()
    r = Reader(source)
    r.keys(doc, "document", ("description", "units", "robots", "parts", "obstacles", "settings"))
    robots_doc = r.get(doc, "robots", "document")
    if not isinstance(robots_doc, list) or not robots_doc:
        raise r.fail("robots", "a non-empty list", robots_doc)
    robots, names = [], set()
    for i, rd in enumerate(robots_doc):
        w = f"robots[{i}]"
        r.keys(rd, w, ("name", "kind", "pose"))
        name = r.text(rd, "name", w)
        kind = r.text(rd, "kind", w)
        if kind not in kinds:
            raise r.fail(f"{w}.kind", f"one of {', '.join(sorted(kinds))}", kind)
        if name in names:
            raise r.fail(f"{w}.name", "a name not used before", name)
        names.add(name)
        robots.append(RobotSpec(name, kinds[kind], r.pose(r.get(rd, "pose", w), f"{w}.pose")))
    parts = []
    for i, pd in enumerate(r.get(doc, "parts", "document", [])):
        w = f"parts[{i}]"
        r.keys(pd, w, ("name", "kind", "shapes", "pose", "placed"))
        name = r.text(pd, "name", w)
        if name in names:
            raise r.fail(f"{w}.name", "a name not used before", name)
        names.add(name)
        parts.append(
            PartSpec(
                name,
                r.text(pd, "kind", w),
                r.shapes(pd, "shapes", w),
                r.pose(r.get(pd, "pose", w), f"{w}.pose"),
                r.flag(pd, "placed", w),
            )
        )
    obstacles = []
    for i, od in enumerate(r.items(doc, "obstacles", "document", default=[])):
        w = f"obstacles[{i}]"
        r.keys(od, w, ("name", "polygon_m"))
        name = r.text(od, "name", w)
        if name in names:
            raise r.fail(f"{w}.name", "a name not used before", name)
        names.add(name)
        pts = tuple(
            r.pair({"p": p}, "p", f"{w}.polygon_m[{j}]")
            for j, p in enumerate(r.items(od, "polygon_m", w))
        )
        if len(pts) < 3:
            raise r.fail(f"{w}.polygon_m", "3 or more points", pts)
        obstacles.append(ObstacleSpec(name, pts))
    settings = r.get(doc, "settings", "document", {})
    r.keys(settings, "settings", ("step_s", "pose_rate_hz"))
    return Scenario(
        robots,
        parts,
        obstacles,
        step=r.number(settings, "step_s", "settings", positive=True, default=0.02),
        pose_rate=r.number(settings, "pose_rate_hz", "settings", positive=True, default=50.0),
        source=source,
    )


def load_scenario(path: str | Path, kinds: dict[str, RobotKind] | None = None) -> Scenario:
    """A scenario file: ``robots`` (name, kind, pose), ``parts`` (name, kind, shapes, pose,
    optional ``placed``: at height, on a rack), optional ``obstacles`` (name, ``polygon_m``),
    ``settings`` (``step_s``, ``pose_rate_hz``).

    Raises:
        DataError: the file is unreadable or a field is wrong (named in the message).
    """
    path = Path(path)
    return parse_scenario(load_json(path), str(path), kinds)
