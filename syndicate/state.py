"""The leader's view of the assembly, shared by the tasks it runs.

What it knows of the robots (the fleet table: name, kind, workspace, what
each carries, which hold it has, whether it is free), each spar's holds, the
rib plans, the intersections' reservations, and what it has seen of the
world's contacts (the catcher's target on a post, a rib's tap). A leader
process sets :data:`LEADER` (:func:`install`); the tasks find it with
:func:`leader`.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any

import ipc
from simulator.geometry import Pose
from simulator.messages import CollisionEvent, ContactEvent
from simulator.model import RobotKind, load_kinds
from syndicate.fleet import Fleet, holds
from syndicate.hybrid import RealRole
from syndicate.insertion import RibPlan, rib_plan
from syndicate.layout import Layout, layout
from syndicate.messages import Progress
from syndicate.traffic import IntersectionManager, footprint
from syndicate.world import World


@dataclass
class LeaderState:
    world: World
    fleet: Fleet
    bus: Any
    steps: list[dict] = field(default_factory=list)
    kinds: dict[str, RobotKind] = field(default_factory=dict)  # robot name -> its kind
    homes: dict[str, Any] = field(default_factory=dict)  # robot name -> its parking space
    holds: dict[str, list[float]] = field(default_factory=dict)  # spar -> hold offsets (m)
    plans: dict[str, RibPlan] = field(default_factory=dict)
    rib_order: list[str] = field(default_factory=list)
    catcher: str = ""
    traffic: IntersectionManager | None = None
    layout: Layout | None = None  # type: ignore[assignment]  # set in __post_init__
    shuffles: int = 0
    installed: list[str] = field(default_factory=list)
    grips: dict[str, Pose] = field(default_factory=dict)  # part -> its pose on its carrier
    taps: set[tuple[str, str]] = field(default_factory=set)  # (sensor robot, part) touched
    touch: dict[tuple[str, str], bool] = field(default_factory=dict)  # ... and touching now
    collisions: list[CollisionEvent] = field(default_factory=list)  # unintended, as seen
    real: dict[str, RealRole] = field(default_factory=dict)  # robot -> its real player
    # The clock's reading when the assembly began: 0 in lockstep; in realtime the wall
    # clock's, so that the steps' times count from the start (not from the machine's boot).
    origin: float = 0.0
    # False for a user's own tree (syndicate run): no assembly layout is needed of the world.
    assembly: bool = True

    def __post_init__(self) -> None:
        by_kind = load_kinds()
        for m in self.world.roster:
            self.kinds[m.name] = by_kind[m.kind]
            self.homes[m.name] = m.home
        ladder, factory = self.world.ladder, self.world.factory
        for s in ladder.spars:
            self.holds[s.name] = holds(s.length)
        # Ribs go in from the larger end: the flipped end rib from outside its posts, then
        # each next one, so that no rib passes one already in place.
        self.rib_order = [r.name for r in sorted(ladder.ribs, key=lambda r: r.station)]
        if self.assembly:
            self.layout = layout(self.world, by_kind)
            self.catcher = next(m.name for m in self.world.roster if m.kind == "rib-catcher")
            for r in ladder.ribs:
                self.plans[r.name] = rib_plan(
                    r, ladder, factory, self.kinds[self.catcher], self.layout.lanes
                )
        self.traffic = IntersectionManager(
            {n: g.polygon for n, g in factory.regions.items() if g.kind == "intersection"}
        )
        for m in self.world.roster:  # each robot holds the floor it starts on
            self.traffic.stand(m.name, footprint(self.kinds[m.name], m.home))
        if isinstance(self.bus, ipc.Module):
            self.bus.subscribe(ContactEvent, self.on_contact)
            self.bus.subscribe(CollisionEvent, lambda c, env=None: self.collisions.append(c))

    def on_contact(self, c: ContactEvent, env: Any = None) -> None:
        key = (c.robot, c.part)
        self.touch[key] = c.touching
        if c.touching:
            self.taps.add(key)

    def touching(self, robot: str, part: str) -> bool:
        return self.touch.get((robot, part), False)

    def progress(self, step: str, detail: str, state: str, sim_time: float) -> None:
        wall = time.monotonic()
        sim_time -= self.origin
        if state == "started":
            self.steps.append(
                {"step": step, "detail": detail, "sim_start": sim_time, "wall_start": wall}
            )
        else:
            for s in reversed(self.steps):
                if s["step"] == step and s["detail"] == detail and "sim_end" not in s:
                    s.update(sim_end=sim_time, wall_end=wall, state=state)
                    break
        self.bus.publish(Progress(step, detail, state, sim_time, wall))


TASK_EVENTS_ENV = "SYNDICATE_TASK_EVENTS"


def task_events() -> bool:
    """Whether the executives publish their life-cycle events (``tdl.NodeEvent``): the
    launcher sets ``SYNDICATE_TASK_EVENTS=1`` for its children when a run is viewed or
    recorded."""
    return os.environ.get(TASK_EVENTS_ENV) == "1"


LEADER: LeaderState | None = None


def install(state: LeaderState) -> LeaderState:
    global LEADER
    LEADER = state
    return state


def leader() -> LeaderState:
    """The leader's state (tasks of the assembly run on the leader)."""
    if LEADER is None:
        raise RuntimeError("this task runs on the leader (syndicate.leader)")
    return LEADER
