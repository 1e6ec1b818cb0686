"""The rib steps of the assembly, as TDL goals on the leader (motion spawned on the robots).

Per rib: retrieval (:func:`fetch_rib`), the carrier shuffle when a
spar-carrier is in the rib-catcher's way (:func:`shuffle_carriers`), post
attachment (:func:`attach_catcher`), insertion (:func:`insert_rib`) and the
catcher's detachment (:func:`detach_catcher`). :func:`install_ribs` strings
them together with TDL constraints so that they overlap where they can: the
catcher shuffles and attaches at the next station while the rib-carrier
fetches the next rib. The geometry is :mod:`syndicate.insertion`.

Every route is a managed :func:`syndicate.traffic.travel` (intersections are
reserved); positions are re-sampled from the simulator after every action.
"""

from __future__ import annotations

import math

from behaviors.commands import grab, lift, move_to, release, rotate_about
from simulator.geometry import Pose
from simulator.messages import AllowContact, WorldQuery, part_pose, robot_pose
from syndicate.hybrid import switch_due
from syndicate.insertion import (
    alternative_hold,
    catcher_start,
    catcher_sweep,
    grip_pose,
    in_the_way,
    posts_side,
    rear_spar_of,
)
from syndicate.parking import park_robot
from syndicate.routes import parking_route, rack_route, road_route, spare_route, to_row
from syndicate.state import LeaderState, leader
from syndicate.traffic import occupy, swept, swept_about, travel
from tdl import TaskException, goal

TOOL_CLEAR = 0.13  # m: a spar-carrier this far back from its grip pose has its gripper clear


class RibNotSeated(TaskException):
    """The rib reached its pose without tapping the catcher's target."""

    rib: str


class NoFreeCarrier(TaskException):
    """A spar-carrier is in the catcher's way and no other carrier is free to take over."""

    rib: str
    offender: str


class CatcherLostContact(TaskException):
    """The catcher's target is not on the post after attaching."""

    rib: str


def _go(lead: LeaderState, robot: str, route: list[Pose]):
    # The floor and the kinds are the site's, whichever cell's state ``lead`` is.
    return travel(lead.traffic, lead.kinds[robot], robot, route)


def _occupy(lead: LeaderState, robot: str, area, call):
    """``call`` (a motion of ``robot``, on its executive) once it holds the floor ``area``."""
    return occupy(lead.traffic, lead.kinds, [robot], area, call, on=robot)


MOUTH_WAIT = 1.5  # m: short of its mouth on the rib road, a carrier waits for the one inserting


@goal
def fetch_rib(ctx, rib: str, carrier: str):
    """Rib retrieval: under the rib's rack with the lift lowered, grab, raise the lift, and
    out to the station's mouth on the rib road, tilted for travel between the spars
    (:func:`pick_rib` then :func:`bring_rib`, in one task)."""
    lead = leader(ctx, rib)
    lead.progress("rib retrieval", rib, "started", ctx.now())
    at = yield from _pick(ctx, lead, rib, carrier)
    yield from _bring(ctx, lead, rib, carrier, at)
    lead.progress("rib retrieval", rib, "done", ctx.now())


@goal
def pick_rib(ctx, rib: str, carrier: str):
    """The first half of rib retrieval: the rib grabbed from its rack and lifted, the
    carrier still under the rack (the planning layer's step, so that a second rib-carrier
    can pick the next rib while the first inserts). With another rib-carrier at work in
    the cell, which may be waiting on the rib road, a carrier at its mouth comes back
    beside the road (the layout's return row) or, where there is none, by the corridor."""
    lead = leader(ctx, rib)
    lead.progress("rib retrieval", rib, "started", ctx.now())
    yield from _pick(ctx, lead, rib, carrier)


@goal
def bring_rib(ctx, rib: str, carrier: str):
    """The second half of rib retrieval: from the rack out to the rib road and along it to
    the station's mouth, or, with another rib-carrier in the cell, to :data:`MOUTH_WAIT`
    short of it (clear of the one inserting there, which comes back down to the mouth)."""
    lead = leader(ctx, rib)
    yield from _bring(ctx, lead, rib, carrier)
    lead.progress("rib retrieval", rib, "done", ctx.now())


def _others(lead, carrier: str) -> list[str]:
    """The other rib-carriers at work in this cell: in its regions, claimed or out of the
    parking lot; or on one of its ribs (one lent from another cell, on its way here)."""
    regions = lead.world.factory.regions
    return [
        n
        for n, r in lead.fleet.robots.items()
        if n != carrier
        and r.kind == "rib-carrier"
        and (
            n in lead.carrying_here
            or (lead.in_cell(n) and (not r.free or regions[r.workspace].kind != "parking"))
        )
    ]


def _pick(ctx, lead, rib: str, carrier: str):
    lanes = lead.layout.lanes
    lead.carrying_here.add(carrier)
    if lead.real:
        yield switch_due(lead.real, "rib retrieval", [carrier])
    state = yield ctx.query(WorldQuery(), to="simulator")
    here, slot = robot_pose(state, carrier), part_pose(state, rib)  # where it really is
    yield ctx.spawn(lift(carrier, False), on=carrier)
    back = None
    if _others(lead, carrier) and _on_road(lead, here):
        # Another may be waiting on the road: back by the return row, or the corridor.
        back = lanes.get("return_row_y", lanes["corridor_y"])
    yield _go(lead, carrier, rack_route(lead.world.factory, lanes, here, slot, back))
    yield ctx.spawn(grab(carrier, rib), on=carrier)
    yield ctx.spawn(lift(carrier, True), on=carrier)
    lead.fleet.robots[carrier].carrying = rib
    # The rib's pose on the carrier, as grabbed: every pose of the insertion is the rib's,
    # turned into the carrier's through it.
    state = yield ctx.query(WorldQuery(), to="simulator")
    lead.grips[rib] = robot_pose(state, carrier).relative(part_pose(state, rib))
    return Pose(slot.x, slot.y, slot.theta)


def _bring(ctx, lead, rib: str, carrier: str, here: Pose | None = None):
    """From under the rack (``here``: where it was sent; sensed if not given) to the rib
    road and along it."""
    plan = lead.plans[rib]
    if here is None:
        here = robot_pose((yield ctx.query(WorldQuery(), to="simulator")), carrier)
    heading = plan.travel_heading - lead.grips[rib].theta
    short = MOUTH_WAIT if _others(lead, carrier) else 0.0  # waits there for the one inserting
    if short:
        lead.short.add(rib)
    yield _go(lead, carrier, road_route(lead.layout, here, heading, plan.mouth[0], short))
    lead.fleet.resample((yield ctx.query(WorldQuery(), to="simulator")), [carrier])


def _clear_mouth(ctx, lead, carrier: str, mouth_x: float):
    """Send a free rib-carrier standing at the mouth (done with its ribs, nothing more to
    do here) off the rib road to the parking lot; ``carrier``'s way up to the mouth then
    waits for the floor, not for the whole drive."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    road = lead.layout.lanes["rib_road_y"]
    for n in lead.free("rib-carrier"):
        at = robot_pose(state, n)
        if n != carrier and math.hypot(at.x - mouth_x, at.y - road) < MOUTH_WAIT:
            lead.fleet.claim([n])
            ctx.executive.spawn(park_robot(lead.station, n, claimed=True))


def _on_road(lead, at: Pose) -> bool:
    """Whether ``at`` is on the rib road, past the depot lane (where a carrier waits)."""
    return lead.layout.on_road(at.x, at.y)


def _rear_carriers(lead, state) -> dict[str, Pose]:
    spar = rear_spar_of(lead.world.ladder).name
    return {r.name: Pose(r.x, r.y, r.theta) for r in state.robots if spar in r.holding}


@goal
def shuffle_carriers(ctx, rib: str):
    """The carrier shuffle, when a spar-carrier is in the rib-catcher's way: a free
    carrier takes an alternative hold on the spar, then the one in the way releases it
    and parks. Nothing happens when nobody is in the way."""
    lead = leader(ctx, rib)
    world, plan = lead.world, lead.plans[rib]
    lanes = lead.layout.lanes
    spar = rear_spar_of(world.ladder)
    kind = lead.kinds[next(n for n in lead.kinds if lead.fleet.robots[n].kind == "spar-carrier")]
    row = lanes["catcher_row_y"]
    state = yield ctx.query(WorldQuery(), to="simulator")
    spar_pose = part_pose(state, spar.name)  # where it is, sensed
    holders = _rear_carriers(lead, state)
    sweep = catcher_sweep(plan, lead.kinds[lead.catcher], row)
    later = [
        catcher_sweep(lead.plans[r], lead.kinds[lead.catcher], row)
        for r in lead.rib_order[lead.rib_order.index(rib) + 1 :]
    ]
    for offender in in_the_way(sweep, holders, kind):
        lead.progress("carrier shuffle", f"{offender} at {rib}", "started", ctx.now())
        if lead.real:
            free = lead.free("spar-carrier")
            yield switch_due(lead.real, "carrier shuffle", [offender, *free[:1]])
        spare = lead.free("spar-carrier")
        if not spare:
            raise NoFreeCarrier(rib, offender)
        new = spare[0]
        lead.fleet.claim([new])
        old_hold = lead.holds[spar.name][lead.fleet.robots[offender].hold]
        others = list(holders.values())
        off = alternative_hold(spar, spar_pose, sweep, later, others, old_hold, kind)
        g = grip_pose(spar_pose, off, posts_side(spar), spar.width)
        back = g.compose(Pose(-TOOL_CLEAR, 0.0, 0.0))
        here = robot_pose(state, new)
        yield _go(lead, new, spare_route(lanes, here, back))
        # The gripper closing on a spar the others hold is intended contact.
        yield ctx.query(AllowContact(new, spar.name, True), to="simulator")
        yield _occupy(lead, new, swept(kind, back, g), move_to(new, g.x, g.y, g.theta))
        yield ctx.spawn(grab(new, spar.name), on=new)  # re-anchors its transform to the spar
        yield ctx.query(AllowContact(new, spar.name, False), to="simulator")
        lead.holds[spar.name].append(off)
        rec = lead.fleet.robots[new]
        rec.carrying, rec.hold = spar.name, len(lead.holds[spar.name]) - 1
        # The one in the way lets go, backs off and parks in its own space.
        was = holders.pop(offender)
        yield ctx.query(AllowContact(offender, spar.name, True), to="simulator")
        yield ctx.spawn(release(offender, spar.name), on=offender)
        clear = was.compose(Pose(-TOOL_CLEAR, 0.0, 0.0))
        yield _occupy(
            lead,
            offender,
            swept(kind, was, clear),
            move_to(offender, clear.x, clear.y, clear.theta),
        )
        yield ctx.query(AllowContact(offender, spar.name, False), to="simulator")
        rec = lead.fleet.robots[offender]
        rec.carrying, rec.hold = "", -1
        home = lead.homes[offender]
        yield _go(lead, offender, parking_route(lanes, clear, home))
        lead.fleet.release([offender])
        holders[new] = g
        state = yield ctx.query(WorldQuery(), to="simulator")
        lead.fleet.resample(state, [new, offender])
        lead.shuffles += 1
        lead.progress("carrier shuffle", f"{offender} at {rib}", "done", ctx.now())


@goal
def stage_catcher(ctx, rib: str, catcher: str):
    """The catcher goes to its row, above where it will attach for ``rib``."""
    lead = leader(ctx, rib)
    row, start = lead.layout.lanes["catcher_row_y"], catcher_start(lead.plans[rib])
    here = robot_pose((yield ctx.query(WorldQuery(), to="simulator")), catcher)
    route = [*to_row(lead.layout.lanes, here, row, start.theta), Pose(start.x, row, start.theta)]
    yield _go(lead, catcher, route)


@goal
def attach_catcher(ctx, rib: str, catcher: str):
    """Post attachment: the catcher comes down behind the rear spar turned by its swing,
    its target on the post, and rotates about the end of its arm into line, perpendicular
    to the spar, keeping the contact."""
    lead = leader(ctx, rib)
    plan = lead.plans[rib]
    row = lead.layout.lanes["catcher_row_y"]
    start = catcher_start(plan)
    lead.progress("post attachment", rib, "started", ctx.now())
    if lead.real:
        yield switch_due(lead.real, "post attachment", [catcher])
    here = robot_pose((yield ctx.query(WorldQuery(), to="simulator")), catcher)
    above = Pose(start.x, row, start.theta)
    yield _go(lead, catcher, [*to_row(lead.layout.lanes, here, row, start.theta), above, start])
    if plan.catcher_swing:  # none for a differential catcher: it came straight in
        yield _occupy(
            lead,
            catcher,
            swept_about(lead.kinds[catcher], start, *plan.target, plan.catcher_swing),
            rotate_about(catcher, *plan.target, plan.catcher_swing),
        )
    spar = rear_spar_of(lead.world.ladder).name
    if not lead.touching(catcher, spar):
        raise CatcherLostContact(rib)
    lead.fleet.resample((yield ctx.query(WorldQuery(), to="simulator")), [catcher])
    lead.progress("post attachment", rib, "done", ctx.now())


@goal
def detach_catcher(ctx, rib: str, catcher: str):
    """Back up to the catcher's row, clear of the ladder."""
    lead = leader(ctx, rib)
    k = lead.plans[rib].catcher
    yield _go(lead, catcher, [Pose(k.x, lead.layout.lanes["catcher_row_y"], k.theta)])
    lead.fleet.resample((yield ctx.query(WorldQuery(), to="simulator")), [catcher])


@goal
def insert_rib(ctx, rib: str, carrier: str, catcher: str):
    """Rib insertion: in between the spars tilted, turn to the entry angle, slide in to
    the pivot, rotate about it until the rib's edge taps the target; lower the lift (the
    rib stays, placed) and leave under the ladder, back out to the rib road."""
    lead = leader(ctx, rib)
    plan, lanes = lead.plans[rib], lead.layout.lanes
    back = lead.grips[rib].inverse()

    def held(p: Pose) -> Pose:  # where the carrier is when the rib is at p
        return p.compose(back)

    final = plan.final
    travel = Pose(plan.mouth[0], plan.mouth[1], plan.travel_heading)
    lead.progress("rib insertion", rib, "started", ctx.now())
    if lead.real:
        yield switch_due(lead.real, "rib insertion", [carrier])
    route = [
        held(travel),
        held(Pose(plan.turn.x, plan.turn.y, plan.travel_heading)),
        held(plan.turn),
        held(plan.contact),
    ]
    if rib in lead.short:  # waiting short of the mouth: up to it, once it is clear
        lead.short.discard(rib)
        yield from _clear_mouth(ctx, lead, carrier, plan.mouth[0])
        rest = lead.layout.road_to(plan.mouth[0], MOUTH_WAIT)[1]
        route[:0] = [Pose(x, y, route[0].theta) for x, y in rest]
    yield _go(lead, carrier, route)
    lead.taps.discard((catcher, rib))
    turn = final.theta - plan.contact.theta
    yield _occupy(
        lead,
        carrier,
        swept_about(lead.kinds[carrier], held(plan.contact), *plan.pivot, turn),
        rotate_about(carrier, *plan.pivot, turn),
    )
    if (catcher, rib) not in lead.taps:
        raise RibNotSeated(rib)
    yield ctx.spawn(lift(carrier, False), on=carrier)  # sets the rib down, in place
    lead.fleet.robots[carrier].carrying = ""
    lead.installed.append(rib)
    out = held(final)
    yield _go(
        lead,
        carrier,
        [
            Pose(plan.mouth[0], out.y, out.theta),
            Pose(plan.mouth[0], lanes["rib_road_y"], out.theta),
        ],
    )
    lead.fleet.resample((yield ctx.query(WorldQuery(), to="simulator")), [carrier])
    lead.carrying_here.discard(carrier)  # in this cell's regions now, as its own are
    lead.progress("rib insertion", rib, "done", ctx.now())
