"""Tutorial 3: a task tree of your own, run on the whole stack against a world.

    syndicate run examples/t03_own_tree.py                    # the default world
    syndicate run examples/t03_own_tree.py --world MY_WORLD   # a folder of your own

``syndicate run`` starts the same processes as the demo (the simulator, every
robot's controller, behaviors and executive, the leader), and the leader runs
this file's ``main`` instead of the wing-ladder assembly (``--task NAME`` runs
another). Every process imports the file, so its tasks can be spawned on the
robots (``on=ROBOT``). The run ends with the same report as the demo's, and
exits 1 if the tree failed or anything collided.

Here the rib-carrier and the rib-catcher each leave their parking space,
drive 3 m along the corridor and come back, at the same time. Their routes
cross where neither is told about the other: the leader's traffic manager
(``syndicate.traffic``) makes each wait for the floor the other holds, and
for the intersection they both cross, so they never meet.
"""

from __future__ import annotations

import math

from simulator.geometry import Pose
from syndicate.state import leader
from syndicate.traffic import travel
from tdl import goal

ROBOTS = ("rib-carrier-1", "rib-catcher-1")


@goal
def out_and_back(ctx, robot: str, metres: float = 3.0):
    """Out of the robot's parking space, ``metres`` along the corridor, and home again."""
    lead = leader(ctx)
    home = lead.homes[robot]
    row = (
        lead.world.factory.regions["Corridor3"].polygon.centroid.y
        if ("Corridor3" in lead.world.factory.regions)
        else home.y + 1.7
    )
    route = [
        Pose(home.x, home.y, 0.0),  # turn where it stands
        Pose(home.x, row, 0.0),  # out to the corridor
        Pose(home.x + metres, row, 0.0),  # along it
        Pose(home.x + metres, row, math.pi),
        Pose(home.x, row, math.pi),  # back
        Pose(home.x, home.y, home.theta),  # and into its space
    ]
    yield travel(lead.traffic, lead.kinds[robot], robot, route)


@goal
def main(ctx):
    """Both robots out and back at once; the traffic manager keeps them apart."""
    for robot in ROBOTS:
        ctx.spawn(out_and_back(robot))
