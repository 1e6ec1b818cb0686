"""The routes of the rib steps, as functions of the world's floor and its layout alone.

The leader's tasks drive them (:mod:`syndicate.ribs`, each pose a ``move_to`` through
:func:`syndicate.traffic.travel`), and the planning layer times them before the run
(:mod:`syndicate.planner.estimate`): one definition of where a robot goes, so that the
plan's durations follow the floor the run drives on.
"""

from __future__ import annotations

from simulator.geometry import Pose
from syndicate.layout import Layout
from syndicate.world import Factory


def out_of_parking(
    factory: Factory, lanes: dict[str, float], here: Pose, heading: float, to_x: float
) -> list[Pose]:
    """The first legs of a route that goes on along a row to ``to_x``: turn to ``heading``
    where it stands, and, from a parking space (off the line to ``to_x``), straight out to
    the corridor first, not along the parked robots."""
    turn = [Pose(here.x, here.y, heading)]
    parked = factory.regions.get(factory.region_of(here.x, here.y) or "")
    if parked is None or parked.kind != "parking" or abs(here.x - to_x) < 1e-6:
        return turn
    return [*turn, Pose(here.x, lanes["corridor_y"], heading)]


def rack_route(
    factory: Factory, lanes: dict[str, float], here: Pose, slot: Pose, back_row: float | None
) -> list[Pose]:
    """A rib-carrier from ``here`` to under the rack at ``slot``: out (of the parking lot,
    or from the mouth down to ``back_row`` where another carrier may wait on the road),
    along the row to the depot lane, along it to the rack's row, and in under the rack."""
    lane = lanes["depot_lane_x"]
    out = out_of_parking(factory, lanes, here, slot.theta, lane)
    if back_row is not None:
        out = [*out, Pose(here.x, back_row, slot.theta)]
    return [
        *out,
        Pose(lane, out[-1].y, slot.theta),
        Pose(lane, slot.y, slot.theta),
        Pose(slot.x, slot.y, slot.theta),
    ]


def road_route(lay: Layout, here: Pose, heading: float, mouth_x: float, short: float) -> list[Pose]:
    """A rib-carrier from under the rack (``here``) out to the depot lane, onto the rib
    road (turning there to the rib's travel ``heading``), and along it to the mouth at
    ``mouth_x``, ``short`` m before it (measured along the road)."""
    (x0, y0), *on = lay.road_to(mouth_x, short)[0]
    return [
        Pose(lay.lanes["depot_lane_x"], here.y, here.theta),
        Pose(x0, y0, here.theta),
        Pose(x0, y0, heading),
        *(Pose(x, y, heading) for x, y in on),
    ]


def to_row(lanes: dict[str, float], here: Pose, row: float, heading: float) -> list[Pose]:
    """Up to a row behind the ladder, facing ``heading``: from the parking lot (turning
    there first, where there is room) by the corridor and the far column, or straight up
    if already at the station."""
    if here.y >= row - 1.0:
        return [Pose(here.x, row, heading)]
    return [
        Pose(here.x, here.y, heading),
        Pose(here.x, lanes["corridor_y"], heading),
        Pose(lanes["outer_column_x"], lanes["corridor_y"], heading),
        Pose(lanes["outer_column_x"], row, heading),
    ]


def spare_route(lanes: dict[str, float], here: Pose, back: Pose) -> list[Pose]:
    """A free spar-carrier from ``here`` (the parking lot) to ``back``, just behind the
    alternative hold it takes in a carrier shuffle: out to the corridor, along it to the
    far column, up to the carriers' row and along it."""
    row, column, corridor = lanes["carrier_row_y"], lanes["outer_column_x"], lanes["corridor_y"]
    return [
        Pose(here.x, here.y, back.theta),
        Pose(here.x, corridor, back.theta),
        Pose(column, corridor, back.theta),
        Pose(column, row, back.theta),
        Pose(back.x, row, back.theta),
        back,
    ]


def parking_route(lanes: dict[str, float], clear: Pose, home: Pose) -> list[Pose]:
    """A spar-carrier let go in a carrier shuffle, from ``clear`` (backed off the spar)
    home: along the carriers' row to the far column, down to the corridor, along it, and
    into its parking space."""
    row, column, corridor = lanes["carrier_row_y"], lanes["outer_column_x"], lanes["corridor_y"]
    return [
        Pose(clear.x, row, clear.theta),
        Pose(column, row, clear.theta),
        Pose(column, corridor, clear.theta),
        Pose(home.x, corridor, clear.theta),
        Pose(home.x, home.y, home.theta),
    ]
