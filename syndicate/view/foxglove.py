"""Foxglove's well-known schemas in a recording: the run shows in Foxglove with no set-up.

:class:`FoxgloveAnnotator` is an :class:`ipc.mcap.Annotator`: central's MCAP
recorder shows it every record, and it adds, in JSON with Foxglove's own JSON
Schemas (``syndicate/data/foxglove``, from github.com/foxglove/schemas, MIT):

- ``/scene`` (``foxglove.SceneUpdate``): the floor's regions (outlines and
  names, frame ``floor``), the parts (filled, coloured by kind, named) and the
  robots (their kind's footprint filled in the kind's colour, the tool and arm
  outlined, the name; in each robot's own frame, ``robot/NAME``), all as 2D
  shapes at z = 0. The whole scene when the world is laid out or changes
  (a grab, a release) and every ``SCENE_PERIOD_S``; the held parts alone every
  ``MOVING_PERIOD_S`` (a held part moves with its holders). Coordinates are
  rounded to 0.1 mm.
- ``/tf`` (``foxglove.FrameTransforms``): each robot's frame in ``floor``, every
  ``MOVING_PERIOD_S`` of simulated time.
- ``/plan/ROBOT`` (``foxglove.PosesInFrame``): where the robot's behavior under
  way is taking it (a ``move_to``'s goal, a translation's end, an arc about a
  point), emptied when the behavior is answered.
- ``/log`` (``foxglove.Log``): the assembly's steps, the report, collisions,
  failed tasks, and the bus's errors (once per query type and asker).

Times are the records' log times (simulated time in lockstep). Colours are the
viewer's (:mod:`syndicate.view.draw`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from functools import cache
from importlib import resources
from typing import Any

from ipc.mcap import Extra
from simulator.geometry import Pose
from syndicate.view.draw import KIND_COLOURS, PART_COLOURS
from syndicate.view.scene import RegionView, Scene

FLOOR = "floor"  # the root frame: the world's
SCENE_PERIOD_S = 5.0  # s (simulated): the whole scene again (a player seeking finds it)
MOVING_PERIOD_S = 0.1  # s (simulated): robot frames, and parts while one is held
SCHEMAS = ("SceneUpdate", "FrameTransforms", "PosesInFrame", "Log")
SHAPES = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")
DEBUG, INFO, WARNING, ERROR = 1, 2, 3, 4  # foxglove.LogLevel


@cache
def schema(name: str) -> dict[str, Any]:
    """Foxglove's JSON Schema ``foxglove.NAME`` as shipped with the package."""
    if name not in SCHEMAS:
        raise KeyError(f"no Foxglove schema {name!r} shipped (have {', '.join(SCHEMAS)})")
    text = resources.files("syndicate").joinpath(f"data/foxglove/{name}.json").read_text()
    return json.loads(text)


def stamp(ns: int) -> dict[str, int]:
    """A Foxglove time from nanoseconds."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def colour(hex_rgb: str, alpha: float = 1.0) -> dict[str, float]:
    """``#rrggbb`` as a Foxglove colour (0 to 1)."""
    r, g, b = (int(hex_rgb[i : i + 2], 16) / 255 for i in (1, 3, 5))
    return {"r": r, "g": g, "b": b, "a": alpha}


def pose(x: float = 0.0, y: float = 0.0, theta: float = 0.0) -> dict[str, Any]:
    """A planar pose (m, rad about z) as a Foxglove pose at z = 0."""
    return {
        "position": {"x": x, "y": y, "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)},
    }


def _point(x: float, y: float, z: float = 0.0) -> dict[str, float]:
    return {"x": round(x, 4), "y": round(y, 4), "z": z}


def _fill(outline: list[tuple[float, float]], rgb: str, alpha: float, z: float) -> dict[str, Any]:
    """A convex outline as a triangle fan (the parts' and robots' shapes are boxes)."""
    points = []
    for i in range(1, len(outline) - 1):
        for x, y in (outline[0], outline[i], outline[i + 1]):
            points.append(_point(x, y, z))
    return {
        "pose": pose(),
        "points": points,
        "color": colour(rgb, alpha),
        "colors": [],
        "indices": [],
    }


def _loop(outline: list[tuple[float, float]], rgb: str, thickness: float, z: float) -> dict:
    return {
        "type": 1,  # LINE_LOOP
        "pose": pose(),
        "thickness": thickness,
        "scale_invariant": False,
        "points": [_point(x, y, z) for x, y in outline],
        "color": colour(rgb),
        "colors": [],
        "indices": [],
    }


def _text(x: float, y: float, text: str, size: float, rgb: str = "#333333") -> dict[str, Any]:
    return {
        "pose": pose(x, y),
        "billboard": True,
        "font_size": size,
        "scale_invariant": True,
        "color": colour(rgb),
        "text": text,
    }


def entity(ns: int, frame: str, ident: str, **shapes: list[dict[str, Any]]) -> dict[str, Any]:
    """A scene entity with every field Foxglove's schema names (unused lists empty)."""
    out: dict[str, Any] = {
        "timestamp": stamp(ns),
        "frame_id": frame,
        "id": ident,
        "lifetime": {"sec": 0, "nsec": 0},  # until replaced
        "frame_locked": frame != FLOOR,
        "metadata": [],
    }
    for kind in SHAPES:
        out[kind] = shapes.get(kind, [])
    return out


def region_entity(ns: int, r: RegionView) -> dict[str, Any]:
    xs = [x for x, _ in r.outline]
    top = max(y for _, y in r.outline)
    return entity(
        ns,
        FLOOR,
        f"region/{r.name}",
        lines=[_loop(r.outline, "#bbbbbb", 0.02, 0.0)],
        texts=[_text((min(xs) + max(xs)) / 2, top - 0.25, r.name, 12, "#888888")],
    )


def log(ns: int, level: int, message: str, name: str) -> dict[str, Any]:
    return {
        "timestamp": stamp(ns),
        "level": level,
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    }


class FoxgloveAnnotator:
    """Adds Foxglove's well-known messages to a recording (see the module's docstring)."""

    def __init__(self) -> None:
        self.scene = Scene()
        self._next_scene = 0  # ns: when the whole scene is due again
        self._next_moving = 0  # ns: robot frames and moving parts
        self._asked: dict[tuple[str, int], str] = {}  # (asker, query id) -> robot
        self._errors: set[tuple[str, tuple[str, ...]]] = set()  # bus errors logged

    def annotate(self, topic: str, data: dict[str, Any], log_time_ns: int) -> Iterable[Extra]:
        """What to add after the record ``data`` on ``topic``."""
        self.scene.apply(topic, data)
        ns = log_time_ns
        out: list[Extra] = []
        if topic in ("sim.Layout", "syn.Floor", "sim.WorldChanged"):
            out.append(self._scene(ns, whole=True))
            out.append(self._frames(ns))
        elif topic == "sim.Poses":
            if ns >= self._next_scene:
                self._next_scene = ns + round(SCENE_PERIOD_S * 1e9)
                out.append(self._scene(ns, whole=True))
            if ns >= self._next_moving:
                self._next_moving = ns + round(MOVING_PERIOD_S * 1e9)
                out.append(self._frames(ns))
                if any(p.holders for p in self.scene.parts.values()):  # moving
                    out.append(self._scene(ns, whole=False))
        elif topic == "beh.Request" and data.get("_kind") == "query":
            out += self._plan(ns, data)
        elif topic == "beh.Result" and data.get("_kind") == "resp":
            for asker in data.get("_receivers", []):
                robot = self._asked.pop((asker, data.get("_query_id", -1)), None)
                if robot is not None:
                    out.append(self._poses(ns, robot, []))
        out += self._logs(ns, topic, data)
        return out

    # ------------------------------------------------------------ the scene

    def _scene(self, ns: int, whole: bool) -> Extra:
        entities = []
        if whole:
            entities += [region_entity(ns, r) for r in self.scene.regions.values()]
            entities += [self._robot(ns, name) for name in sorted(self.scene.robots)]
        parts = self.scene.parts
        entities += [self._part(ns, n) for n in sorted(parts) if whole or parts[n].holders]
        return Extra("/scene", schema("SceneUpdate"), {"deletions": [], "entities": entities})

    def _part(self, ns: int, name: str) -> dict[str, Any]:
        p = self.scene.parts[name]
        rgb = PART_COLOURS.get(p.kind, "#999999")
        alpha = 1.0 if p.placed or p.holders else 0.75
        outlines = p.world_outlines()
        fills = [_fill(o, rgb, alpha, 0.01) for o in outlines]
        texts = [_text(p.pose.x, p.pose.y, name, 10, "#333333")]
        return entity(ns, FLOOR, f"part/{name}", triangles=fills, texts=texts)

    def _robot(self, ns: int, name: str) -> dict[str, Any]:
        r = self.scene.robots[name]
        rgb = KIND_COLOURS.get(r.kind, "#555555")
        fills = [_fill(o, rgb, 0.55, 0.02) for o in r.footprint]
        lines = [_loop(o, rgb, 0.01, 0.03) for o in [*r.arm, r.tool] if o]
        return entity(
            ns,
            f"robot/{name}",
            f"robot/{name}",
            triangles=fills,
            lines=lines,
            texts=[_text(0.0, 0.0, name, 11, "#000000")],
        )

    def _frames(self, ns: int) -> Extra:
        transforms = []
        for name in sorted(self.scene.robots):
            p = self.scene.robots[name].pose
            q = pose(p.x, p.y, p.theta)
            transforms.append(
                {
                    "timestamp": stamp(ns),
                    "parent_frame_id": FLOOR,
                    "child_frame_id": f"robot/{name}",
                    "translation": q["position"],
                    "rotation": q["orientation"],
                }
            )
        return Extra("/tf", schema("FrameTransforms"), {"transforms": transforms})

    # ------------------------------------------------------------ plans

    def _plan(self, ns: int, d: dict[str, Any]) -> list[Extra]:
        robot, behavior, a = d.get("robot", ""), d.get("behavior", ""), d.get("args", {})
        view = self.scene.robots.get(robot)
        if view is None:
            return []
        here = view.pose
        if behavior == "move_to":
            goal = [here, Pose(a["x"], a["y"], a.get("theta", here.theta))]
        elif behavior in ("translate", "move_until_contact"):
            goal = [here, Pose(here.x + a["dx"], here.y + a["dy"], here.theta)]
        elif behavior == "rotate":
            goal = [here, Pose(here.x, here.y, here.theta + a["angle"])]
        elif behavior == "rotate_about":
            goal = _arc(here, a["px"], a["py"], a["angle"])
        else:
            return []
        self._asked[(d.get("_sender", ""), d.get("_query_id", -1))] = robot
        return [self._poses(ns, robot, goal)]

    def _poses(self, ns: int, robot: str, poses: list[Pose]) -> Extra:
        return Extra(
            f"/plan/{robot}",
            schema("PosesInFrame"),
            {
                "timestamp": stamp(ns),
                "frame_id": FLOOR,
                "poses": [pose(p.x, p.y, p.theta) for p in poses],
            },
        )

    # ------------------------------------------------------------ log

    def _logs(self, ns: int, topic: str, d: dict[str, Any]) -> list[Extra]:
        sender = d.get("_sender", "")
        if topic == "syn.Progress":
            level = ERROR if d["state"] == "failed" else INFO
            entry = log(ns, level, f"{d['step']}: {d['detail']} {d['state']}", sender)
        elif topic == "syn.Report":
            report = json.loads(d["json"])
            ok = report.get("ok", True)
            entry = log(ns, INFO if ok else ERROR, f"report: {'ok' if ok else 'failed'}", sender)
        elif topic == "sim.Collision":
            entry = log(ns, ERROR, f"collision: {d['a']} and {d['b']}", sender)
        elif topic == "tdl.NodeEvent" and d.get("point") == "failed":
            entry = log(ns, WARNING, f"{d['task']} ({d['interval']}) failed", d.get("agent", ""))
        elif d.get("_kind") == "error":
            # Once per query type and asker: a module polling for readiness at start-up is
            # answered an error until its peer is up, hundreds of times.
            key = (topic, tuple(d.get("_receivers", [])))
            if key in self._errors:
                return []
            self._errors.add(key)
            to = ", ".join(key[1])
            entry = log(ns, DEBUG, f"{topic}: a query of {to} answered with an error", sender)
        else:
            return []
        return [Extra("/log", schema("Log"), entry)]


def _arc(start: Pose, px: float, py: float, angle: float, steps: int = 12) -> list[Pose]:
    """Poses along a rotation of ``start`` by ``angle`` about the point (px, py)."""
    return [start.rotated_about(px, py, angle * k / steps) for k in range(steps + 1)]
