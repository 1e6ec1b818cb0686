"""What a viewer knows of a run, built from the bus's messages as JSON data.

The same :class:`Scene` is fed live (the viewer converts each message with
:func:`ipc.mcap.to_json`) or from a recording (:func:`ipc.mcap.read_mcap`):
``scene.apply(topic, data)``. It keeps every robot's pose and trail, every
part's pose (held parts follow their holders, by the transform taken when
the world last changed), the floor's regions (``syn.Floor``), the steps of
the assembly, the task trees of the executives (from ``tdl.NodeEvent``),
collisions and the simulated time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from simulator.geometry import Pose

TRAIL_STEP_M = 0.05  # a trail keeps a point every this many metres


@dataclass
class RobotView:
    name: str
    kind: str
    pose: Pose
    lift_up: bool = True
    holding: list[str] = field(default_factory=list)
    trail: list[tuple[float, float]] = field(default_factory=list)
    # The kind's outlines in the robot's frame (m), from sim.Layout (empty: not known).
    footprint: list[list[tuple[float, float]]] = field(default_factory=list)
    tool: list[tuple[float, float]] = field(default_factory=list)
    arm: list[list[tuple[float, float]]] = field(default_factory=list)


@dataclass
class PartView:
    name: str
    kind: str
    outlines: list[list[tuple[float, float]]]  # in the part's frame
    pose: Pose
    holders: dict[str, Pose] = field(default_factory=dict)  # robot -> part pose in its frame
    placed: bool = False  # set down at height by a lift (a rib in the ladder)

    def world_outlines(self) -> list[list[tuple[float, float]]]:
        return [[self.pose.apply(*v) for v in o] for o in self.outlines]


@dataclass
class RegionView:
    name: str
    kind: str
    outline: list[tuple[float, float]]  # m, on the floor


@dataclass
class TaskView:
    agent: str
    node: int
    parent: int
    task: str
    label: str
    interval: str
    point: str
    status: str
    time: float


class Scene:
    """The state of a run as far as the messages applied so far tell."""

    def __init__(self) -> None:
        self.time = 0.0
        self.robots: dict[str, RobotView] = {}
        self.regions: dict[str, RegionView] = {}  # from syn.Floor
        self.parts: dict[str, PartView] = {}
        self.steps: list[dict[str, Any]] = []  # every Progress, in order
        self.tasks: dict[tuple[str, int], TaskView] = {}
        self.collisions: list[dict[str, Any]] = []
        self.report: dict[str, Any] | None = None
        self.messages = 0

    # ------------------------------------------------------------ feeding

    def apply(self, topic: str, data: dict[str, Any]) -> None:
        """Take one message (its name and its JSON data) into the scene."""
        self.messages += 1
        sim = data.get("_sim_time")
        if sim is not None and sim > self.time:
            self.time = sim
        handler = _HANDLERS.get(topic)
        if handler is not None:
            handler(self, data)

    def _layout(self, d: dict[str, Any]) -> None:
        for r in d["robots"]:
            view = self.robots.setdefault(r["name"], RobotView(r["name"], r["kind"], Pose(0, 0, 0)))
            view.footprint = [[(x, y) for x, y in o] for o in r.get("footprint", [])]
            view.tool = [(x, y) for x, y in r.get("tool", [])]
            view.arm = [[(x, y) for x, y in o] for o in r.get("arm", [])]
        for p in d["parts"]:
            outlines = [[(x, y) for x, y in o] for o in p["outlines"]]
            self.parts[p["name"]] = PartView(p["name"], p["kind"], outlines, Pose(0, 0, 0))
        self._state(d["state"])

    def _state(self, s: dict[str, Any]) -> None:
        self.time = max(self.time, s["time"])
        for r in s["robots"]:
            view = self.robots.setdefault(r["name"], RobotView(r["name"], r["kind"], Pose(0, 0, 0)))
            view.kind, view.lift_up, view.holding = r["kind"], r["lift_up"], list(r["holding"])
            self._move(view, Pose(r["x"], r["y"], r["theta"]))
        for p in s["parts"]:
            part = self.parts.get(p["name"])
            if part is None:
                part = self.parts[p["name"]] = PartView(p["name"], p["kind"], [], Pose(0, 0, 0))
            part.pose = Pose(p["x"], p["y"], p["theta"])
            before = set(part.holders)
            part.holders = {
                h: self.robots[h].pose.relative(part.pose) for h in p["holders"] if h in self.robots
            }
            if before and not part.holders:  # set down: by a lift (placed) or dropped
                lowered = {r["name"] for r in s["robots"] if not r["lift_up"]}
                part.placed = part.placed or bool(before & lowered)

    def _floor(self, d: dict[str, Any]) -> None:
        for r in d["regions"]:
            self.regions[r["name"]] = RegionView(
                r["name"], r["kind"], [(x, y) for x, y in r["outline"]]
            )

    def _changed(self, d: dict[str, Any]) -> None:
        self._state(d["state"])

    def _poses(self, d: dict[str, Any]) -> None:
        self.time = max(self.time, d["time"])
        for r in d["robots"]:
            view = self.robots.get(r["name"])
            if view is None:
                view = self.robots[r["name"]] = RobotView(r["name"], "", Pose(0, 0, 0))
            self._move(view, Pose(r["x"], r["y"], r["theta"]))
        for part in self.parts.values():
            if part.holders:
                holder, grip = next(iter(part.holders.items()))
                part.pose = self.robots[holder].pose.compose(grip)

    def _move(self, view: RobotView, pose: Pose) -> None:
        view.pose = pose
        last = view.trail[-1] if view.trail else None
        if last is None or (last[0] - pose.x) ** 2 + (last[1] - pose.y) ** 2 >= TRAIL_STEP_M**2:
            view.trail.append((pose.x, pose.y))

    def _progress(self, d: dict[str, Any]) -> None:
        self.steps.append(d)

    def _node(self, d: dict[str, Any]) -> None:
        self.tasks[(d["agent"], d["node"])] = TaskView(
            d["agent"],
            d["node"],
            d["parent"],
            d["task"],
            d["label"],
            d["interval"],
            d["point"],
            d["status"],
            d["time"],
        )

    def _collision(self, d: dict[str, Any]) -> None:
        self.collisions.append(d)

    def _report(self, d: dict[str, Any]) -> None:
        self.report = json.loads(d["json"])

    # ------------------------------------------------------------ reading

    def current_steps(self) -> list[str]:
        """The steps under way now, as ``step: detail``."""
        open_: dict[tuple[str, str], bool] = {}
        for s in self.steps:
            open_[(s["step"], s["detail"])] = s["state"] == "started"
        return [f"{step}: {detail}" for (step, detail), on in open_.items() if on]

    def task_lines(self, limit: int = 40) -> list[tuple[int, str, str]]:
        """The live task trees as (depth, text, status), depth first; finished subtrees
        beyond the most recent few are left out."""
        children: dict[tuple[str, int], list[TaskView]] = {}
        roots = []
        for t in self.tasks.values():
            if t.parent == 0:
                roots.append(t)
            else:
                children.setdefault((t.agent, t.parent), []).append(t)
        out: list[tuple[int, str, str]] = []

        def walk(t: TaskView, depth: int) -> None:
            if len(out) >= limit:
                return
            name = t.label or t.task
            out.append((depth, f"{t.agent}: {name}" if depth == 0 else name, t.status))
            kids = sorted(children.get((t.agent, t.node), []), key=lambda k: k.node)
            live = [k for k in kids if k.status not in ("achieved", "terminated")]
            for k in live or kids[-1:]:
                walk(k, depth + 1)

        for r in sorted(roots, key=lambda t: (t.agent != "leader", t.agent, t.node)):
            if r.status not in ("achieved", "terminated") or r.agent == "leader":
                walk(r, 0)
        return out


_HANDLERS = {
    "sim.Layout": Scene._layout,
    "syn.Floor": Scene._floor,
    "sim.WorldChanged": Scene._changed,
    "sim.Poses": Scene._poses,
    "syn.Progress": Scene._progress,
    "tdl.NodeEvent": Scene._node,
    "sim.Collision": Scene._collision,
    "syn.Report": Scene._report,
}
