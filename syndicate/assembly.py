"""The wing-assembly task library: TDL task trees for the leader and the robots' executives.

The leader runs :func:`assemble_wing_ladder`; it spawns a task per spar and
per rib, and motion tasks on the robots' own executives (``on=`` the robot).
What the leader knows of the robots (names, kinds, workspaces, what they
hold) is :func:`syndicate.state.leader`, while a leader runs in this process.
The rib steps are in :mod:`syndicate.ribs`.

Spar retrieval: the group for a spar and its hold points
come from the spar's length (:func:`syndicate.fleet.holds`); each carrier
takes a hold on the spar's outer face (the posts are on the inner face),
approaching by a collision-free route: turn in its parking space, up its own
lane to the depot's staging row, along the row, up the lane beside the spar.
Carriers go one at a time along the staging row, farthest hold first.
"""

from __future__ import annotations

from shapely.ops import unary_union

from behaviors.commands import group_grab, group_rotate, group_translate
from simulator.geometry import Pose
from simulator.messages import WorldQuery, part_pose, robot_pose
from syndicate.hybrid import switch_due
from syndicate.insertion import grip_pose, posts_side
from syndicate.layout import approach_legs
from syndicate.ribs import (
    attach_catcher,
    detach_catcher,
    fetch_rib,
    insert_rib,
    shuffle_carriers,
    stage_catcher,
)
from syndicate.state import leader, leaders
from syndicate.traffic import occupy, swept, swept_about, travel
from tdl import TaskException, goal


class NotEnoughRobots(TaskException):
    """The roster lacks robots of a kind that a step needs."""

    kind: str
    needed: int
    free: int


@goal
def fetch_spar(ctx, spar: str, carriers: list[str]):
    """Spar retrieval: the carriers take their holds and grab the spar (on the leader)."""
    lead = leader(ctx, spar)
    part = lead.world.ladder.part(spar)
    offsets = lead.holds[spar]
    staging = lead.layout.lanes["staging_y"]
    if len(offsets) != len(carriers):
        raise ValueError(f"{spar} needs {len(offsets)} carriers, got {len(carriers)}")
    # Where the spar really lies (sensed, not its nominal slot).
    state = yield ctx.query(WorldQuery(), to="simulator")
    slot = part_pose(state, spar)
    grips = [grip_pose(slot, o, posts_side(part), part.width) for o in offsets]
    # Farthest from the staging row first, so nobody blocks a lane.
    order = sorted(zip(carriers, range(len(grips)), grips), key=lambda c: -abs(c[2].y - staging))
    lead.progress("spar retrieval", spar, "started", ctx.now())
    if lead.real:
        yield switch_due(lead.real, "spar retrieval", carriers)
    for robot, i, g in order:
        here = robot_pose(state, robot)
        yield travel(lead.traffic, lead.kinds[robot], robot, approach_legs(here, g, staging)[1:])
        lead.fleet.moved(robot, g.x, g.y)
        lead.fleet.robots[robot].hold = i
    yield group_grab(carriers, spar)  # together: none touches it while another holds it
    for robot in carriers:
        lead.fleet.robots[robot].carrying = spar
    lead.progress("spar retrieval", spar, "done", ctx.now())
    return [r for r, _, _ in order]


@goal
def group_motion(ctx, team: list[str], call, motion: tuple[float, ...]):
    """A group motion of ``team`` once it holds the floor it sweeps: ``motion`` is (dx, dy)
    for a translation, (px, py, angle) for a rotation about a point."""
    lead = leader(ctx)
    state = yield ctx.query(WorldQuery(), to="simulator")
    area = []
    for r in team:
        here, kind = robot_pose(state, r), lead.kinds[r]
        if len(motion) == 3:
            area.append(swept_about(kind, here, *motion))
        else:
            dx, dy = motion
            area.append(swept(kind, here, Pose(here.x + dx, here.y + dy, here.theta)))
    return (yield occupy(lead.traffic, lead.kinds, team, unary_union(area), call))


@goal
def carry_spar(ctx, spar: str, team: list[str]):
    """Carry a spar in rigid formation from the depot to its assembled pose at the station,
    step by step as the layout planned it (its route: about the pivot, up to the transit
    row, along it, down into place; or a path over the free floor), each step a group
    motion once the group holds the floor it sweeps."""
    lead = leader(ctx, spar)
    at = part_pose((yield ctx.query(WorldQuery(), to="simulator")), spar)
    lead.progress("carrying in formation", spar, "started", ctx.now())
    if lead.real:
        yield switch_due(lead.real, "carrying in formation", team)
    for step in lead.layout.carries[spar]:
        motion, at = step.motion(at)
        if len(motion) == 3:
            yield group_motion(team, group_rotate(team, *motion), motion)
        elif any(abs(d) > 1e-9 for d in motion):
            yield group_motion(team, group_translate(team, *motion), motion)
    state = yield ctx.query(WorldQuery(), to="simulator")
    lead.fleet.resample(state, team)  # positions re-sampled after the action
    lead.progress("carrying in formation", spar, "done", ctx.now())


@goal
def assemble_wing_ladder(ctx, station: str = ""):
    """The whole assembly: both spars, then the five ribs (at ``station``: on a site of
    several cells, each cell's ladder with the cell's own robots).

    The rear spar's team goes first (its lane lies between the spars); the
    front spar is fetched while the rear one is carried, and carried once the
    rear one is at the station. The first rib is fetched while the spars are
    carried (after them, where a carry crosses the rib road). Per rib, the catcher
    shuffles carriers out of its way and attaches while the rib-carrier fetches the
    rib; the rib goes in once both are done.
    """
    lead = leader(ctx, station or None)
    if lead.real:  # roles played by real robots from the start
        yield switch_due(lead.real, "", [m.name for m in lead.world.roster])
    teams = {}
    rear, front = lead.layout.carry_order
    for spar in (rear, front):
        team = lead.free("spar-carrier")[: len(lead.holds[spar])]
        if len(team) < len(lead.holds[spar]):
            raise NotEnoughRobots("spar-carrier", len(lead.holds[spar]), len(team))
        teams[spar] = team
        lead.fleet.claim(team)
    fetch_rear = ctx.spawn(fetch_spar(rear, teams[rear]), label="fetch-rear")
    carry_rear = ctx.spawn(carry_spar(rear, teams[rear]), serial=fetch_rear)
    fetch_front = ctx.spawn(fetch_spar(front, teams[front]), serial=fetch_rear)
    carry_front = ctx.spawn(carry_spar(front, teams[front]), serial=[carry_rear, fetch_front])
    carrier = lead.free("rib-carrier")[0]
    catcher = lead.catcher
    lead.fleet.claim([carrier, catcher])
    staged = ctx.spawn(stage_catcher(lead.rib_order[0], catcher))
    inserted = detached = None
    # The first rib comes along the rib road while the spars are carried, unless a carry
    # crosses the road (a narrow link corridor, shared in time): then after the carries.
    first = [carry_rear, carry_front] if lead.layout.road_shared else None
    for rib in lead.rib_order:
        before = inserted or first
        fetch = ctx.spawn(fetch_rib(rib, carrier), **({"serial": before} if before else {}))
        after = [carry_rear, carry_front, staged] if detached is None else detached
        shuffle = ctx.spawn(shuffle_carriers(rib), serial=after)
        attach = ctx.spawn(attach_catcher(rib, catcher), serial=shuffle)
        inserted = ctx.spawn(insert_rib(rib, carrier, catcher), serial=[fetch, attach, carry_front])
        detached = ctx.spawn(detach_catcher(rib, catcher), serial=inserted)
    yield detached
    lead.fleet.release([carrier, catcher])
    return lead.fleet.table()


@goal
def assemble_site(ctx):
    """Every cell's ladder at once, each with its own cell's robots (the leader's own
    tree for a site; the planning layer, syndicate.planner, can do better)."""
    yield [assemble_wing_ladder(station) for station in leaders(ctx).stations]
