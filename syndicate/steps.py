"""The assembly's steps as tasks the planning layer hands the leader, at any level of detail.

Each task names a station (its cell's workspace) and a part; the robots are
optional. Given none, the leader infers them from its fleet table: the free
robots of the right kind in that station's cell (architecture.md, Toward
planning: workspaces). Given some, it checks them (kind, free) and, for a
robot that is not in the cell yet, waits until it has arrived (at most
``ARRIVAL_S``). So the planner can say as little as ``insert_rib_at("Station1",
"rib-3")`` or assign every robot of every step.

Part names may be the ladder's own (``rib-3``) or the site's (``L1.rib-3``).
"""

from __future__ import annotations

from simulator.messages import WorldQuery
from syndicate.assembly import NotEnoughRobots, carry_spar, fetch_spar
from syndicate.parking import park
from syndicate.ribs import (
    attach_catcher,
    bring_rib,
    detach_catcher,
    fetch_rib,
    insert_rib,
    pick_rib,
    shuffle_carriers,
)
from syndicate.ribs import stage_catcher as _stage
from syndicate.state import LeaderState, leader
from tdl import TaskException, goal

ARRIVAL_S = 600.0  # how long a step waits for a named robot to reach its cell (sim s)


class AssignmentError(TaskException):
    """A step was given a robot that can not serve it (unknown, of another kind, or busy)."""

    robot: str
    why: str


class SparsNotInPlace(TaskException):
    """A rib step was asked for before both spars were at the station."""

    station: str
    missing: list


def part_name(lead: LeaderState, name: str) -> str:
    """The site's name of a part of this cell's ladder, given its own or the site's."""
    names = [p.name for p in (*lead.world.ladder.spars, *lead.world.ladder.ribs)]
    if name in names:
        return name
    full = [n for n in names if n.endswith("." + name)]
    if len(full) == 1:
        return full[0]
    raise KeyError(f"no part {name!r} in the ladder at {lead.station} (parts: {', '.join(names)})")


def _wait_in_cell(ctx, lead: LeaderState, robot: str):
    """Wait until ``robot`` is in the cell (its workspace re-sampled each second)."""
    waited = 0.0
    while not lead.in_cell(robot):
        if waited >= ARRIVAL_S:
            raise AssignmentError(robot, f"not in {lead.station}'s cell after {ARRIVAL_S:.0f} s")
        yield ctx.sleep(1.0)
        waited += 1.0
        lead.fleet.resample((yield ctx.query(WorldQuery(), to="simulator")), [robot])


def _assign(ctx, lead: LeaderState, kind: str, count: int, named: list[str]):
    """``count`` robots of ``kind`` for a step: ``named`` checked (and waited for), or the
    cell's free ones inferred. Claimed when this returns."""
    if not named:
        free = lead.free(kind)
        if len(free) < count:
            raise NotEnoughRobots(kind, count, len(free))
        team = free[:count]
    else:
        if len(named) != count:
            raise AssignmentError(",".join(named), f"the step needs {count} {kind}(s)")
        for robot in named:
            rec = lead.fleet.robots.get(robot)
            if rec is None:
                raise AssignmentError(robot, "no such robot on the site")
            if rec.kind != kind:
                raise AssignmentError(robot, f"a {rec.kind}, the step needs a {kind}")
            if not rec.free:
                raise AssignmentError(robot, "not free")
        for robot in named:
            yield from _wait_in_cell(ctx, lead, robot)
        team = list(named)
    lead.fleet.claim(team)
    return team


def _holding(lead: LeaderState, part: str) -> list[str]:
    return sorted(r.name for r in lead.fleet.robots.values() if r.carrying == part)


@goal
def fetch_spar_at(ctx, station: str, spar: str, team: list | None = None):
    """Spar retrieval at ``station``: ``team`` (or the cell's free spar-carriers, as many
    as the spar has holds) take their holds and grab it. Returns the team."""
    lead = leader(ctx, station)
    spar = part_name(lead, spar)
    robots = yield from _assign(ctx, lead, "spar-carrier", len(lead.holds[spar]), team or [])
    return (yield fetch_spar(spar, robots))


@goal
def carry_spar_at(ctx, station: str, spar: str):
    """Carry ``spar`` in formation to its place at ``station`` (by the robots holding it)."""
    lead = leader(ctx, station)
    spar = part_name(lead, spar)
    team = sorted(_holding(lead, spar), key=lambda n: lead.fleet.robots[n].hold)
    if not team:
        raise AssignmentError(spar, "nobody holds it (fetch it first)")
    yield carry_spar(spar, team)
    lead.delivered.add(spar)
    return team


def _spars_in_place(lead: LeaderState) -> None:
    missing = [s.name for s in lead.world.ladder.spars if s.name not in lead.delivered]
    if missing:
        raise SparsNotInPlace(lead.station, missing)


@goal
def stage_catcher_at(ctx, station: str, catcher: str = ""):
    """The rib-catcher (``catcher`` or the cell's free one) to its row at ``station``."""
    lead = leader(ctx, station)
    (robot,) = yield from _assign(ctx, lead, "rib-catcher", 1, [catcher] if catcher else [])
    yield _stage(lead.rib_order[0], robot)
    lead.staged = robot
    lead.fleet.release([robot])
    return robot


@goal
def fetch_rib_at(ctx, station: str, rib: str, carrier: str = ""):
    """Rib retrieval: ``carrier`` (or the cell's free rib-carrier) fetches ``rib``."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    (robot,) = yield from _assign(ctx, lead, "rib-carrier", 1, [carrier] if carrier else [])
    yield fetch_rib(rib, robot)
    return robot  # still claimed: it holds the rib until it is inserted


@goal
def pick_rib_at(ctx, station: str, rib: str, carrier: str = ""):
    """The first half of rib retrieval: ``carrier`` (or the cell's free rib-carrier) grabs
    ``rib`` and lifts it, and waits under its rack (claimed) to bring it."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    (robot,) = yield from _assign(ctx, lead, "rib-carrier", 1, [carrier] if carrier else [])
    yield pick_rib(rib, robot)
    return robot


@goal
def bring_rib_at(ctx, station: str, rib: str):
    """The second half: the robot holding ``rib`` brings it to the station's mouth."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    carrier = _holding(lead, rib)
    if not carrier:
        raise AssignmentError(rib, "nobody holds it (pick it first)")
    yield bring_rib(rib, carrier[0])
    return carrier[0]


@goal
def shuffle_at(ctx, station: str, rib: str):
    """The carrier shuffle for ``rib`` (nothing when nobody is in the catcher's way)."""
    lead = leader(ctx, station)
    _spars_in_place(lead)
    yield shuffle_carriers(part_name(lead, rib))


@goal
def attach_at(ctx, station: str, rib: str, catcher: str = ""):
    """The rib-catcher (``catcher`` or the cell's free one) attaches to the post for ``rib``."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    _spars_in_place(lead)
    (robot,) = yield from _assign(ctx, lead, "rib-catcher", 1, [catcher] if catcher else [])
    yield attach_catcher(rib, robot)
    lead.attached[rib] = robot
    return robot


@goal
def insert_at(ctx, station: str, rib: str):
    """Rib insertion: the robot carrying ``rib`` puts it in, the catcher attached for it
    catching it."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    _spars_in_place(lead)
    carrier = _holding(lead, rib)
    if not carrier or rib not in lead.attached:
        raise AssignmentError(rib, "insertion needs the rib fetched and the catcher attached")
    yield insert_rib(rib, carrier[0], lead.attached[rib])
    lead.fleet.release(carrier)
    return carrier[0]


@goal
def detach_at(ctx, station: str, rib: str):
    """The catcher lets go of the post it attached to for ``rib``, back to its row."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    robot = lead.attached.pop(rib)
    yield detach_catcher(rib, robot)
    lead.fleet.release([robot])
    return robot


@goal
def insert_rib_at(ctx, station: str, rib: str, carrier: str = "", catcher: str = ""):
    """ "Insert ``rib`` at ``station``": the whole of a rib's steps, every robot inferred
    unless named: the rib fetched while the carriers shuffle and the catcher attaches,
    then inserted, then the catcher detached. Needs both spars in place."""
    lead = leader(ctx, station)
    rib = part_name(lead, rib)
    _spars_in_place(lead)
    if lead.staged is None:
        yield stage_catcher_at(station, catcher)
    fetch = ctx.spawn(fetch_rib_at(station, rib, carrier))
    shuffle = ctx.spawn(shuffle_at(station, rib))
    attach = ctx.spawn(attach_at(station, rib, catcher), serial=shuffle)
    inserted = ctx.spawn(insert_at(station, rib), serial=[fetch, attach])
    yield ctx.spawn(detach_at(station, rib), serial=inserted)
    return rib


@goal
def deliver_spars_at(ctx, station: str):
    """Both spars to ``station``, each fetched and carried by the cell's free carriers (the
    later spar fetched while the first is carried, as the assembly does)."""
    lead = leader(ctx, station)
    first, second = lead.layout.carry_order
    fetch_a = ctx.spawn(fetch_spar_at(station, first), label="fetch-first")
    carry_a = ctx.spawn(carry_spar_at(station, first), serial=fetch_a)
    fetch_b = ctx.spawn(fetch_spar_at(station, second), serial=fetch_a)
    yield ctx.spawn(carry_spar_at(station, second), serial=[carry_a, fetch_b])


@goal
def enter_cell(ctx, station: str, robot: str = "", kind: str = "", source: str = ""):
    """ "Cross to ``station`` and enter its cell": ``robot`` (or the first free robot of
    ``kind`` in ``source``'s cell) leaves its parking space straight out to the corridor
    row, drives along it (through the link between the cells, every leg reserved on the
    floor) and backs into a free space of the cell's parking lot. Its workspace is the
    cell's when this ends (the paper's "cross Intersection1 and enter Station1")."""
    lead = leader(ctx, station)
    if not robot:
        if not kind or not source:
            raise AssignmentError("", "enter_cell needs a robot, or a kind and a source")
        free = leader(ctx, source).free(kind)
        if not free:
            raise NotEnoughRobots(kind, 1, 0)
        robot = free[0]
    lead.fleet.claim([robot])
    lead.progress("cell change", f"{robot} to {station}", "started", ctx.now())
    yield from park(ctx, lead, robot)
    lead.fleet.release([robot])
    lead.progress("cell change", f"{robot} to {station}", "done", ctx.now())
    return robot
