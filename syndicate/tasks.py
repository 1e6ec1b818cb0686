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

from behaviors.tasks import group_grab, group_rotate, group_translate, move_to
from simulator.geometry import Pose, wrap
from simulator.messages import WorldQuery, part_pose, robot_pose
from syndicate.insertion import grip_pose, posts_side
from syndicate.ribs import (
    attach_catcher,
    detach_catcher,
    fetch_rib,
    insert_rib,
    shuffle_carriers,
    stage_catcher,
)
from syndicate.state import leader
from tdl import goal

STANDOFF = 0.06  # m: carriers drive up their lane this far back from the grip, as parts
# lie at an angle (a spar's taper) and their faces drift toward the lane along their length
STAGING_Y = 0.5  # m: the depot's staging row, below the parts


@goal
def approach(ctx, robot: str, x: float, y: float, theta: float):
    """A carrier's route from where it is to a grip pose (runs on the robot's executive)."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    me = robot_pose(state, robot)
    back = Pose(x, y, theta).compose(Pose(-STANDOFF, 0.0, 0.0))
    yield move_to(robot, me.x, me.y, theta)  # turn in place first
    yield move_to(robot, me.x, STAGING_Y, theta)  # up its own lane
    yield move_to(robot, back.x, STAGING_Y, theta)  # along the staging row
    yield move_to(robot, back.x, back.y, theta)  # up the lane beside the spar
    yield move_to(robot, x, y, theta)  # onto the grip


@goal
def fetch_spar(ctx, spar: str, carriers: list[str]):
    """Spar retrieval: the carriers take their holds and grab the spar (on the leader)."""
    lead = leader()
    part = lead.world.ladder.part(spar)
    offsets = lead.holds[spar]
    if len(offsets) != len(carriers):
        raise ValueError(f"{spar} needs {len(offsets)} carriers, got {len(carriers)}")
    # Where the spar really lies (sensed, not its nominal slot).
    slot = part_pose((yield ctx.query(WorldQuery(), to="simulator")), spar)
    grips = [grip_pose(slot, o, posts_side(part), part.width) for o in offsets]
    # Farthest from the staging row first, so nobody blocks a lane.
    order = sorted(zip(carriers, range(len(grips)), grips), key=lambda c: -abs(c[2].y - STAGING_Y))
    lead.progress("spar retrieval", spar, "started", ctx.now())
    for robot, i, g in order:
        yield ctx.spawn(approach(robot, g.x, g.y, g.theta), on=robot)
        lead.fleet.moved(robot, g.x, g.y)
        lead.fleet.robots[robot].hold = i
    yield group_grab(carriers, spar)  # together: none touches it while another holds it
    for robot in carriers:
        lead.fleet.robots[robot].carrying = spar
    lead.progress("spar retrieval", spar, "done", ctx.now())
    return [r for r, _, _ in order]


@goal
def carry_spar(ctx, spar: str, team: list[str]):
    """Carry a spar in rigid formation from the depot to its assembled pose at the station:
    rotate about the route's pivot, up to its transit row, along it, down into place."""
    lead = leader()
    factory = lead.world.factory
    part = lead.world.ladder.part(spar)
    final = factory.assembled(part)
    slot = part_pose((yield ctx.query(WorldQuery(), to="simulator")), spar)
    (px, py), row = factory.routes[spar]
    turn = wrap(final.theta - slot.theta)
    lead.progress("carrying in formation", spar, "started", ctx.now())
    yield group_rotate(team, px, py, turn)
    turned = slot.rotated_about(px, py, turn)
    yield group_translate(team, 0.0, row - turned.y)
    yield group_translate(team, final.x - turned.x, 0.0)
    yield group_translate(team, 0.0, final.y - row)
    state = yield ctx.query(WorldQuery(), to="simulator")
    lead.fleet.resample(state, team)  # positions re-sampled after the action
    lead.progress("carrying in formation", spar, "done", ctx.now())


@goal
def assemble_wing_ladder(ctx):
    """The whole assembly: both spars, then the five ribs.

    The rear spar's team goes first (its lane lies between the spars); the
    front spar is fetched while the rear one is carried, and carried once the
    rear one is at the station. The first rib is fetched while the spars are
    carried. Per rib, the catcher shuffles carriers out of its way and attaches
    while the rib-carrier fetches the rib; the rib goes in once both are done.
    """
    lead = leader()
    teams = {}
    for spar in ("rear-spar", "front-spar"):
        teams[spar] = lead.fleet.free("spar-carrier")[: len(lead.holds[spar])]
        lead.fleet.claim(teams[spar])
    fetch_rear = ctx.spawn(fetch_spar("rear-spar", teams["rear-spar"]), label="fetch-rear")
    carry_rear = ctx.spawn(carry_spar("rear-spar", teams["rear-spar"]), serial=fetch_rear)
    fetch_front = ctx.spawn(fetch_spar("front-spar", teams["front-spar"]), serial=fetch_rear)
    carry_front = ctx.spawn(
        carry_spar("front-spar", teams["front-spar"]), serial=[carry_rear, fetch_front]
    )
    carrier = lead.fleet.free("rib-carrier")[0]
    catcher = lead.catcher
    lead.fleet.claim([carrier, catcher])
    staged = ctx.spawn(stage_catcher(lead.rib_order[0], catcher))
    inserted = detached = None
    for rib in lead.rib_order:
        fetch = ctx.spawn(fetch_rib(rib, carrier), **({"serial": inserted} if inserted else {}))
        after = [carry_rear, carry_front, staged] if detached is None else detached
        shuffle = ctx.spawn(shuffle_carriers(rib), serial=after)
        attach = ctx.spawn(attach_catcher(rib, catcher), serial=shuffle)
        inserted = ctx.spawn(insert_rib(rib, carrier, catcher), serial=[fetch, attach, carry_front])
        detached = ctx.spawn(detach_catcher(rib, catcher), serial=inserted)
    yield detached
    lead.fleet.release([carrier, catcher])
    return lead.fleet.table()
