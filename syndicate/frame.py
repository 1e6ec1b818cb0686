"""The run's frame: a factory whose ladder runs along y is run turned a quarter (along -x,
a half).

The layout (:mod:`syndicate.layout`) lays lanes, rows and routes along the ladder's
span, which it takes to be the factory's x axis. A factory drawn with the station north
or south of the depot (the span along y) is the same floor turned by 90 degrees: it is
turned back on loading, exactly (coordinates swapped and negated, no rounding), and
every process of the run works in that turned frame. :attr:`Factory.frame
<syndicate.world.Factory.frame>` keeps where the run's frame lies in ``factory.json``'s,
so what is shown to the user (the check's problems, the report's positions) is mapped
back with :func:`to_file`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

from shapely.geometry import Polygon

from simulator.geometry import Pose, wrap

if TYPE_CHECKING:
    from syndicate.world import Factory

QUARTER = math.pi / 2
SPAN_TOLERANCE = math.radians(10.0)  # how near a quarter turn a span must be to be turned


def quarter_turns(cad_theta: float) -> int:
    """How many quarter turns (counter-clockwise) take the run's frame to the file's: 1
    for a span along +y, -1 along -y, 2 along -x (the ladder built the other way round),
    0 along x (or on no axis: the check says so)."""
    t = wrap(cad_theta)
    for k in (1, -1, 2):
        if abs(wrap(t - k * QUARTER)) <= SPAN_TOLERANCE:
            return k
    return 0


def _point(k: int, x: float, y: float) -> tuple[float, float]:
    """``(x, y)`` turned by ``k`` quarter turns, exactly."""
    for _ in range(k % 4):
        x, y = -y, x
    return x, y


def _pose(k: int, p: Pose) -> Pose:
    x, y = _point(k, p.x, p.y)
    return Pose(x, y, wrap(p.theta + k * QUARTER))


def _polygon(k: int, g: Polygon) -> Polygon:
    return Polygon(
        [_point(k, *c) for c in g.exterior.coords],
        [[_point(k, *c) for c in ring.coords] for ring in g.interiors],
    )


def turned(factory: Factory, k: int) -> Factory:
    """``factory`` turned by ``k`` quarter turns about the origin, with its frame kept."""
    if k % 4 == 0:
        return factory
    regions = {
        n: dataclasses.replace(r, polygon=_polygon(k, r.polygon))
        for n, r in factory.regions.items()
    }
    lots = {
        n: dataclasses.replace(
            lot,
            first=_point(k, *lot.first),
            direction=_point(k, *lot.direction),
            theta=wrap(lot.theta + k * QUARTER),
        )
        for n, lot in factory.parking.items()
    }
    back = Pose(0.0, 0.0, wrap(factory.frame.theta - k * QUARTER))
    return dataclasses.replace(
        factory,
        regions=regions,
        parking=lots,
        slots={n: _pose(k, p) for n, p in factory.slots.items()},
        cad_origin=_pose(k, factory.cad_origin),
        obstacles={n: _polygon(k, g) for n, g in factory.obstacles.items()},
        frame=back,
    )


def to_file(factory: Factory, x: float, y: float) -> tuple[float, float]:
    """A point of the run's frame in ``factory.json``'s frame."""
    k = round(factory.frame.theta / QUARTER)
    return _point(k, x, y)


def describe(factory: Factory) -> dict | None:
    """The report's ``frame`` entry: None when the run's frame is the file's."""
    k = round(factory.frame.theta / QUARTER)
    if k % 4 == 0:
        return None
    return {
        "turned_deg": -90 * k,
        "note": "the run laid out and simulated the factory turned by turned_deg about the "
        "origin (its ladder along x); positions in this report are factory.json's",
    }
