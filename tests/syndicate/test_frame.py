"""A factory whose ladder runs along y is laid out turned a quarter (syndicate.frame): the
same floor as the one along x, exactly; what the user is told is in their file's frame."""

from __future__ import annotations

import json
import math
import sys

import pytest
from shapely.geometry import Point, Polygon

from simulator.model import DataError, load_kinds
from syndicate.precheck import check_world
from syndicate.world import load_world
from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "examples" / "worlds"))
import make_worlds

KINDS = load_kinds()


def _write(tmp_path, doc) -> object:
    path = tmp_path / "factory.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("k", [1, -1, 2])
def test_a_turned_factory_is_laid_out_as_the_one_along_x(tmp_path, k) -> None:
    """k = 1, -1: the station north, south of the depot; 2: west, the ladder built the
    other way round (its span along -x)."""
    along_x = load_world(factory=_write(tmp_path, make_worlds.factory(5))).factory
    doc = make_worlds.quarter_turned(make_worlds.factory(5), k)
    depot, station = (
        Polygon(doc["regions"][n]["polygon_m"]).centroid for n in ("Depot1", "Station1")
    )
    if k == 2:  # in the file, the station is west of it
        assert station.x - depot.x < -5.0
    else:  # north (south) of it
        assert (station.y - depot.y) * k > 5.0
    turned = load_world(factory=_write(tmp_path, doc)).factory
    assert math.remainder(turned.frame.theta - k * math.pi / 2, 2 * math.pi) == pytest.approx(0)
    for name, region in along_x.regions.items():
        assert region.polygon.equals_exact(turned.regions[name].polygon, 1e-12), name
    for part, slot in along_x.slots.items():
        got = turned.slots[part]
        assert (got.x, got.y) == pytest.approx((slot.x, slot.y), abs=1e-12)
        assert math.remainder(got.theta - slot.theta, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    assert turned.cad_origin.theta == pytest.approx(along_x.cad_origin.theta, abs=1e-12)
    assert turned.parking["Parking1"].space(3).x == pytest.approx(
        along_x.parking["Parking1"].space(3).x
    )


def test_the_checks_places_are_the_files(tmp_path) -> None:
    doc = make_worlds.turned(ribs=5)
    # A post on the rib road (y = 1.3 m along x is x = -1.3 m in the turned file).
    post = [[-1.4, 13.0], [-1.2, 13.0], [-1.2, 13.2], [-1.4, 13.2]]
    doc["obstacles"] = [{"name": "post-1", "polygon_m": post}]
    _, problems = check_world(load_world(factory=_write(tmp_path, doc)), KINDS)
    (hit,) = [p for p in problems if "post-1" in p.what]
    assert Polygon(post).buffer(1e-6).contains(Point(hit.x, hit.y))  # told in the file's frame


def test_hand_set_lanes_in_a_turned_factory_are_refused(tmp_path) -> None:
    doc = make_worlds.turned(ribs=5)
    doc["lanes"] = {"rib_road_y_m": 1.3}
    with pytest.raises(DataError, match=r"factory.json: lanes: expected none, in a factory whose"):
        load_world(factory=_write(tmp_path, doc))


def test_a_ladder_built_the_other_way_round_is_laid_out_turned_a_half(tmp_path) -> None:
    """corner mirrored, the station south of the depot and the ladder reversed: turned a
    half, its rib road comes round the corner to the station's edge away from the rear
    spar's rows, and the check finds nothing (the run: ok, docs/worlds.md)."""
    ladder = tmp_path / "wing_ladder.json"
    ladder.write_text(json.dumps(make_worlds.ladder(make_worlds.FLOOR_RIBS)))
    world = load_world(ladder=ladder, factory=_write(tmp_path, make_worlds.corner_south()))
    f = world.factory
    assert math.remainder(f.frame.theta - math.pi, 2 * math.pi) == pytest.approx(0)
    lay, problems = check_world(world, KINDS)
    assert problems == [] and lay is not None
    (_, y0), (x1, y1), (x2, y2) = lay.road
    assert y0 == y1 and x1 == x2 and y2 == lay.lanes["rib_road_y"]
    rear = max(world.ladder.spars, key=lambda s: f.assembled(s).y)
    assert lay.lanes["rib_road_y"] < f.assembled(rear).y  # the road on the front's side
