"""The wing-assembly task library: TDL task trees for the leader and the robots' executives.

The leader runs :func:`assemble_wing_ladder`; it spawns a task per spar and
per rib, and motion tasks on the robots' own executives (``on=`` the robot).
What the leader knows of the robots (names, kinds, workspaces, what they
hold) is in :data:`LEADER` while a leader runs in this process.

Implemented so far: spar retrieval. The group for a spar and its hold points
come from the spar's length (:func:`syndicate.fleet.holds`); each carrier
takes a hold on the spar's outer face (the posts are on the inner face),
approaching by a collision-free route: turn in its parking space, up its own
lane to the depot's staging row, along the row, up the lane beside the spar.
Carriers go one at a time along the staging row, farthest hold first.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from behaviors.tasks import group_grab, group_rotate, group_translate, move_to
from simulator.geometry import Pose, wrap
from simulator.messages import WorldQuery
from syndicate.fleet import Fleet, holds
from syndicate.messages import Progress
from syndicate.world import World
from tdl import goal

GAP = 0.005  # m between a carrier's base and the spar's face when it grips
STANDOFF = 0.06  # m: carriers drive up their lane this far back from the grip, as parts
# lie at an angle (a spar's taper) and their faces drift toward the lane along their length
STAGING_Y = 0.5  # m: the depot's staging row, below the parts


@dataclass
class LeaderState:
    """The leader's view, shared by the tasks it runs."""

    world: World
    fleet: Fleet
    bus: Any
    steps: list[dict] = field(default_factory=list)

    def progress(self, step: str, detail: str, state: str, sim_time: float) -> None:
        wall = time.monotonic()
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


LEADER: LeaderState | None = None


def _leader() -> LeaderState:
    if LEADER is None:
        raise RuntimeError("this task runs on the leader (syndicate.leader)")
    return LEADER


def grip_pose(spar_pose: Pose, offset: float, posts_side: float, width: float) -> Pose:
    """Where a carrier stands to grip a spar at ``offset`` m along it: on the face away from
    the posts (``posts_side``: the sign of the posts' local y), facing the spar."""
    d = width / 2 + 0.30 + GAP  # the spar-carrier's base reaches 0.30 m ahead of its centre
    at = spar_pose.compose(Pose(offset, -posts_side * d, 0.0))
    return Pose(at.x, at.y, spar_pose.theta + posts_side * math.pi / 2)


@goal
def approach(ctx, robot: str, x: float, y: float, theta: float):
    """A carrier's route from where it is to a grip pose (runs on the robot's executive)."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    me = next(r for r in state.robots if r.name == robot)
    back = Pose(x, y, theta).compose(Pose(-STANDOFF, 0.0, 0.0))
    yield move_to(robot, me.x, me.y, theta)  # turn in place first
    yield move_to(robot, me.x, STAGING_Y, theta)  # up its own lane
    yield move_to(robot, back.x, STAGING_Y, theta)  # along the staging row
    yield move_to(robot, back.x, back.y, theta)  # up the lane beside the spar
    yield move_to(robot, x, y, theta)  # onto the grip


@goal
def fetch_spar(ctx, spar: str, carriers: list[str]):
    """Spar retrieval: the carriers take their holds and grab the spar (on the leader)."""
    lead = _leader()
    part = lead.world.ladder.part(spar)
    offsets = holds(part.length)
    if len(offsets) != len(carriers):
        raise ValueError(f"{spar} needs {len(offsets)} carriers, got {len(carriers)}")
    slot = lead.world.factory.slots[spar]
    posts_side = math.copysign(
        1.0, part.pose.relative(Pose(part.posts[0].x, part.posts[0].y, 0.0)).y
    )
    grips = [grip_pose(slot, o, posts_side, part.width) for o in offsets]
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
    lead = _leader()
    factory = lead.world.factory
    part = lead.world.ladder.part(spar)
    slot, final = factory.slots[spar], factory.assembled(part)
    (px, py), row = factory.routes[spar]
    turn = wrap(final.theta - slot.theta)
    lead.progress("carrying in formation", spar, "started", ctx.now())
    yield group_rotate(team, px, py, turn)
    turned = slot.rotated_about(px, py, turn)
    yield group_translate(team, 0.0, row - turned.y)
    yield group_translate(team, final.x - turned.x, 0.0)
    yield group_translate(team, 0.0, final.y - row)
    state = yield ctx.query(WorldQuery(), to="simulator")
    for r in state.robots:  # positions re-sampled after the action
        if r.name in team:
            lead.fleet.moved(r.name, r.x, r.y)
    lead.progress("carrying in formation", spar, "done", ctx.now())


@goal
def assemble_wing_ladder(ctx):
    """The whole assembly (so far: both spars retrieved and carried into place).

    The rear spar's team goes first (its lane lies between the spars); the
    front spar is fetched while the rear one is carried, and carried once the
    rear one is at the station.
    """
    lead = _leader()
    teams = {}
    for spar in ("rear-spar", "front-spar"):
        part = lead.world.ladder.part(spar)
        teams[spar] = lead.fleet.free("spar-carrier")[: len(holds(part.length))]
        lead.fleet.claim(teams[spar])
    fetch_rear = ctx.spawn(fetch_spar("rear-spar", teams["rear-spar"]), label="fetch-rear")
    carry_rear = ctx.spawn(carry_spar("rear-spar", teams["rear-spar"]), serial=fetch_rear)
    fetch_front = ctx.spawn(fetch_spar("front-spar", teams["front-spar"]), serial=fetch_rear)
    carry_front = ctx.spawn(
        carry_spar("front-spar", teams["front-spar"]), serial=[carry_rear, fetch_front]
    )
    yield [carry_rear, carry_front]
    return lead.fleet.table()
