"""A robot to a free space of its cell's parking lot: the cell change's last leg, and where a
rib-carrier done with its ribs waits, off the rib road."""

from __future__ import annotations

import math

from simulator.geometry import Pose
from simulator.messages import WorldQuery, robot_pose
from syndicate.state import LeaderState, leader
from syndicate.traffic import travel
from tdl import goal

CLEAR = 0.3  # m: a space this close to another robot is taken


def park(ctx, lead: LeaderState, robot: str):
    """Drive ``robot`` (claimed by the caller) from where it is straight out to the
    corridor row, along it (every leg reserved on the floor) and back into the first free
    space of this cell's lot, which becomes its home."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    here = robot_pose(state, robot)
    lot = next(iter(lead.world.factory.parking.values()))
    used = [(r.x, r.y) for r in state.robots if r.name != robot]
    space = next(
        lot.space(i)
        for i in range(lot.count)
        if all(math.hypot(lot.space(i).x - x, lot.space(i).y - y) > CLEAR for x, y in used)
    )
    row = lead.layout.lanes["corridor_y"]
    route = [
        Pose(here.x, here.y, space.theta),
        Pose(here.x, row, space.theta),
        Pose(space.x, row, space.theta),
        space,
    ]
    yield travel(lead.traffic, lead.kinds[robot], robot, route)
    lead.homes[robot] = space
    lead.fleet.resample((yield ctx.query(WorldQuery(), to="simulator")), [robot])


@goal
def park_robot(ctx, station: str, robot: str, claimed: bool = False):
    """``robot`` to a free space of ``station``'s cell's lot (claimed here unless the caller
    has), released there."""
    lead = leader(ctx, station)
    if not claimed:
        lead.fleet.claim([robot])
    yield from park(ctx, lead, robot)
    lead.fleet.release([robot])
