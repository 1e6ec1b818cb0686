"""The leader's view of the assembly, shared by the tasks it runs.

What it knows of the robots (the fleet table: name, kind, workspace, what
each carries, which hold it has, whether it is free), each spar's holds, the
rib plans, the intersections' reservations, and what it has seen of the
world's contacts (the catcher's target on a post, a rib's tap). A leader
process gives its executive the cells' states (:func:`install`: a :class:`Leaders` in
its ``resources``); its tasks find them with :func:`leader` ``(ctx, name)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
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
    # What the steps (syndicate.steps) have done: spars at the station, the catcher on
    # its row, which catcher is attached for which rib.
    delivered: set[str] = field(default_factory=set)
    staged: str | None = None
    attached: dict[str, str] = field(default_factory=dict)
    installed: list[str] = field(default_factory=list)
    grips: dict[str, Pose] = field(default_factory=dict)  # part -> its pose on its carrier
    short: set[str] = field(default_factory=set)  # ribs brought short of their mouth (waiting)
    # Rib-carriers at work on this cell's ribs, from the pick to the insertion's end: one
    # lent from another cell is at work here before it stands in this cell's regions.
    carrying_here: set[str] = field(default_factory=set)
    taps: set[tuple[str, str]] = field(default_factory=set)  # (sensor robot, part) touched
    touch: dict[tuple[str, str], bool] = field(default_factory=dict)  # ... and touching now
    collisions: list[CollisionEvent] = field(default_factory=list)  # unintended, as seen
    real: dict[str, RealRole] = field(default_factory=dict)  # robot -> its real player
    # The clock's reading when the assembly began: 0 in lockstep; in realtime the wall
    # clock's, so that the steps' times count from the start (not from the machine's boot).
    origin: float = 0.0
    # False for a user's own tree (syndicate run): no assembly layout is needed of the world.
    assembly: bool = True
    # Shared by the cells of a site (one floor, one fleet): given, it is not made here.
    shared_traffic: IntersectionManager | None = None

    def __post_init__(self) -> None:
        by_kind = load_kinds()
        for rec in self.fleet.robots.values():  # every robot of the site: one floor
            self.kinds[rec.name] = by_kind[rec.kind]
        for m in self.world.roster:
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
            self._plan_ribs()
        if self.shared_traffic is not None:
            self.traffic = self.shared_traffic
        else:
            self.traffic = IntersectionManager(
                {n: g.polygon for n, g in factory.regions.items() if g.kind == "intersection"}
            )
            for m in self.world.roster:  # each robot holds the floor it starts on
                self.traffic.stand(m.name, footprint(self.kinds[m.name], m.home))
        if isinstance(self.bus, ipc.Module):
            self.bus.subscribe(ContactEvent, self.on_contact)
            self.bus.subscribe(CollisionEvent, lambda c, env=None: self.collisions.append(c))

    def _plan_ribs(self) -> None:
        """Each rib's insertion. A differential catcher comes straight in to its post: it
        cannot swing in about the end of its arm, a point ahead of its axle line."""
        ladder, factory, kind = self.world.ladder, self.world.factory, self.kinds[self.catcher]
        swing = 0.0 if kind.drive == "differential" else 1.0
        for r in ladder.ribs:
            self.plans[r.name] = rib_plan(r, ladder, factory, kind, self.layout.lanes, swing)

    def play_real(self, roles: dict[str, RealRole]) -> None:
        """The roles real robots play (by robot). A role played by a differential base is
        planned for one from the start: its kind here is that kind with a differential
        drive, so its travel turns to face along each line (syndicate.traffic.travel)."""
        self.real = dict(roles)
        changed = False
        for robot, role in roles.items():
            kind = self.kinds.get(robot)
            if kind is not None and role.drive != kind.drive:
                self.kinds[robot] = replace(kind, drive=role.drive)
                changed = True
        if changed and self.assembly:
            self._plan_ribs()

    def on_contact(self, c: ContactEvent, env: Any = None) -> None:
        key = (c.robot, c.part)
        self.touch[key] = c.touching
        if c.touching:
            self.taps.add(key)

    @property
    def station(self) -> str:
        return self.world.factory.station

    def in_cell(self, name: str) -> bool:
        """Whether a robot is in this cell's workspaces (its regions)."""
        return self.fleet.robots[name].workspace in self.world.factory.regions

    def free(self, kind: str) -> list[str]:
        """The free robots of a kind in this cell, in name order (a robot in another cell
        is another station's, until it comes here)."""
        return [n for n in self.fleet.free(kind) if self.in_cell(n)]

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


class Leaders:
    """The leader's states, one per cell of the site (the first is the default), as its
    executive's tasks share them (``ctx.resources["leader"]``)."""

    def __init__(self, states: list[LeaderState]) -> None:
        if not states:
            raise ValueError("a leader has a state for one cell at least")
        self.default = states[0]
        self.by_station = {s.station: s for s in states}

    @property
    def stations(self) -> list[str]:
        return list(self.by_station)

    def of(self, name: str | None = None) -> LeaderState:
        """The state of the cell whose station or part ``name`` is (None: the first)."""
        if name is None or len(self.by_station) <= 1:
            return self.default
        if name in self.by_station:
            return self.by_station[name]
        for s in self.by_station.values():
            if any(p.name == name for p in (*s.world.ladder.spars, *s.world.ladder.ribs)):
                return s
        raise KeyError(f"no station or part {name!r} on this site ({', '.join(self.by_station)})")


RESOURCE = "leader"  # the name of the leader's states in its executive's resources


def install(executive: Any, state: LeaderState, *more: LeaderState) -> LeaderState:
    """Give ``executive`` these as the leader's states (one per cell of the site; the first
    is the default); returns the first."""
    executive.resources[RESOURCE] = Leaders([state, *more])
    return state


def leaders(ctx: Any) -> Leaders:
    """The leader's states, as its tasks see them (``ctx``: a task's context)."""
    found = ctx.resources.get(RESOURCE)
    if found is None:
        raise RuntimeError("this task runs on the leader (syndicate.leader)")
    return found


def leader(ctx: Any, name: str | None = None) -> LeaderState:
    """The leader's state (tasks of the assembly run on the leader); on a site of several
    cells, the state of the cell whose station or part ``name`` is."""
    return leaders(ctx).of(name)


def site_states(site: Any, bus: Any, assembly: bool = True) -> list[LeaderState]:
    """A state per cell of a site (:class:`syndicate.site.Site`), sharing one fleet table
    and one floor (reservations): a robot may work in any cell. A site of one cell is
    that world's state, as it always was."""
    fleet = Fleet.of(site if len(site.cells) > 1 else site.cells[0].factory, site.roster)
    if len(site.cells) == 1:
        return [LeaderState(site.cells[0], fleet, bus, assembly=assembly)]
    by_kind = load_kinds()
    traffic = IntersectionManager(
        {n: g.polygon for n, g in site.regions.items() if g.kind == "intersection"}
    )
    for m in site.roster:
        traffic.stand(m.name, footprint(by_kind[m.kind], m.home))
    return [
        LeaderState(c, fleet, bus, assembly=assembly, shared_traffic=traffic) for c in site.cells
    ]
