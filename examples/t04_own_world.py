"""Tutorial 4: a world of your own (a small workshop) and a tree of your own for it.

    syndicate run examples/t04_own_world.py --world examples/worlds/workshop

or, from Python, one call that returns the run report::

    import syndicate
    report = syndicate.run("examples/t04_own_world.py", world="examples/worlds/workshop")

The world is three files in a folder (docs/worlds.md): ``factory.json`` (the
regions of a 12 m by 7 m workshop: Stores, where the parts lie on racks, a
Bench, a Bay of parking spaces, the Aisle between them), ``roster.json`` (two
rib-carriers) and ``wing_ladder.json`` (the parts on the racks). Nothing of the
wing-ladder assembly runs: the leader runs this file's ``main``.

The tree is a stocktake. Each robot takes a share of the racks, drives along
the Aisle to stand in front of each of its parts, senses where the part lies
(a world query: the simulator plays the robot's sensor) and records how far
it is from its nominal slot, then goes back to its parking space. The two
robots work at once; the traffic manager keeps them apart in the Aisle. The
root's result, the table of offsets, is the run report's ``result`` (``--seed
N`` moves the parts on their racks by up to 3 mm: see docs/assembly.md).
"""

from __future__ import annotations

import math

from simulator.geometry import Pose
from simulator.messages import WorldQuery
from syndicate.state import leader
from syndicate.traffic import travel
from tdl import goal

SHARES = {"rib-carrier-1": ("front-spar", "rear-spar"), "rib-carrier-2": ("rib-1", "rib-3")}
STANDOFF_M = 0.9  # how far south of the racks' edge a robot stands to look (in the Aisle)


@goal
def inspect(ctx, robot: str, parts: tuple[str, ...]):
    """Stand in front of each part, measure its offset from its slot (mm), go home."""
    lead = leader(ctx)
    factory = lead.world.factory
    home = lead.homes[robot]
    row = factory.regions["Aisle"].polygon.centroid.y
    offsets = {}
    # Straight out of its parking space into the Aisle, then along it.
    yield travel(lead.traffic, lead.kinds[robot], robot, [Pose(home.x, row, math.pi / 2)])
    for part in parts:
        slot = factory.slots[part]
        yield travel(lead.traffic, lead.kinds[robot], robot, [Pose(slot.x, row, math.pi / 2)])
        state = yield ctx.query(WorldQuery(), to="simulator")
        seen = next(p for p in state.parts if p.name == part)
        offsets[part] = round(1000 * math.hypot(seen.x - slot.x, seen.y - slot.y), 3)
    yield travel(
        lead.traffic,
        lead.kinds[robot],
        robot,
        [Pose(home.x, row, math.pi / 2), Pose(home.x, home.y, home.theta)],
    )
    return offsets


@goal
def main(ctx):
    """Both robots take stock at once; the result is every part's offset from its slot."""
    tasks = [ctx.spawn(inspect(robot, parts)) for robot, parts in SHARES.items()]
    yield tasks
    table = {}
    for t in tasks:
        table.update(t.result)
    return table  # the run report's "result"
