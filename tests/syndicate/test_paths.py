"""Carries planned over the free floor (syndicate.paths): a world whose pillars leave no
straight row gets a path whose every sweep is clear of them, the same path every time;
a pillar that closes the only way is refused, naming the gap and the group's width."""

from __future__ import annotations

import json
import math
import re
import shutil

import pytest
from shapely.ops import unary_union

from simulator.geometry import Pose
from simulator.model import DataError, load_kinds
from syndicate.layout import (
    Layout,
    LayoutError,
    carry_clearance,
    carry_order,
    derive_lanes,
    floor,
    group_parts,
    layout,
    spar_route,
)
from syndicate.paths import CarryStep, GroupBody, _ways_between, sweep_clear
from syndicate.precheck import check_world
from syndicate.world import load_world
from tests.conftest import ROOT

PILLARS = ROOT / "examples" / "worlds" / "pillars"
KINDS = load_kinds()


@pytest.fixture(scope="module")
def pillars():
    world = load_world(directory=PILLARS)
    return world, layout(world, KINDS)


def test_one_rotation_about_a_point_takes_a_pose_to_another() -> None:
    a, b = Pose(1.0, 2.0, 0.3), Pose(2.5, 1.2, -0.4)
    (way, *_) = _ways_between(a, b)
    assert [s.kind for s in way] == ["about"]
    _, end = way[0].motion(a)
    assert (end.x, end.y) == pytest.approx((b.x, b.y), abs=1e-9)
    assert math.remainder(end.theta - b.theta, math.tau) == pytest.approx(0.0, abs=1e-9)


def test_no_straight_row_passes_the_pillars_so_the_carry_is_planned(pillars) -> None:
    world, lay = pillars
    lanes = derive_lanes(world, KINDS)
    rear, front = (world.ladder.part(n) for n in carry_order(world.ladder))
    ok = carry_clearance(world, KINDS, rear, Layout(lanes, {}), [front], [])
    with pytest.raises(LayoutError, match="no route carries rear-spar"):
        spar_route(world, KINDS, rear, ok)
    assert {"paths.rear-spar", "paths.front-spar"} <= set(lay.derived)
    assert lay.routes == {}


def test_every_step_of_a_planned_carry_sweeps_clear_of_the_pillars(pillars) -> None:
    world, lay = pillars
    f = world.factory
    pillars_shape = unary_union(list(f.obstacles.values()))
    room = floor(f)
    sc = KINDS["spar-carrier"]
    for spar in world.ladder.spars:
        body = GroupBody(group_parts(spar, Pose(0.0, 0.0, 0.0), sc))
        at = f.slots[spar.name]
        swept_area = []

        def record(s, b, into=swept_area) -> bool:
            into.append(unary_union([s, b]))
            return True

        for step in lay.carries[spar.name]:
            assert step.kind in ("about", "spin", "line")
            _, at = sweep_clear(body, at, step, record)
        area = unary_union(swept_area)
        assert area.intersection(pillars_shape).area == 0.0
        assert area.difference(room.buffer(1e-6)).area < 1e-9
        final = f.assembled(spar)
        assert (at.x, at.y) == pytest.approx((final.x, final.y), abs=1e-9)
        assert math.remainder(at.theta - final.theta, math.tau) == pytest.approx(0, abs=1e-9)
        # The path passes the pillars: somewhere beside pillar-1, somewhere below rack-1.
        assert len(lay.carries[spar.name]) >= 2


def test_the_same_world_plans_the_same_carry(pillars) -> None:
    world, lay = pillars
    again = layout(world, KINDS)
    assert again.carries == lay.carries


def _refused(tmp_path, change) -> list[str]:
    folder = tmp_path / "world"
    shutil.copytree(PILLARS, folder)
    path = folder / "factory.json"
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))
    _, problems = check_world(load_world(directory=folder), KINDS)
    return [str(p) for p in problems]


def test_a_pillar_that_closes_the_only_way_is_refused_naming_the_gap(tmp_path) -> None:
    # A wall across the link corridor, 0.5 m short of its far side: narrower than a group.
    # And one across the corridor toward the station from the parking lot, the other way.
    wall = {"name": "wall-1", "polygon_m": [[16.5, 0.9], [16.8, 0.9], [16.8, 5.4], [16.5, 5.4]]}
    other = {
        "name": "wall-2",
        "polygon_m": [[16.5, -1.7], [16.8, -1.7], [16.8, -0.1], [16.5, -0.1]],
    }
    problems = _refused(tmp_path, lambda d: d["obstacles"].extend([wall, other]))
    (msg,) = [p for p in problems if "no path for rear-spar's group" in p]
    # 0.5 m between the wall and the corridor's side, less the 5 cm kept from an obstacle,
    # plus the 1 cm the floor's seams widen it by
    assert "from Depot1 to Station1: the narrowest gap is 0.46 m at (16.6, 5.7)" in msg
    assert "the group needs 0.73 m" in msg  # the spar, its posts and its carriers


@pytest.mark.parametrize(
    ("obstacle", "field"),
    [
        ({"name": "x", "polygon_m": [[50, 50], [51, 50], [51, 51]]}, "obstacles[3].polygon_m"),
        ({"name": "rack-1", "polygon_m": [[9, 1], [9.2, 1], [9.2, 1.2]]}, "obstacles[3].name"),
        ({"polygon_m": [[9, 1], [9.2, 1]]}, "obstacles[3].polygon_m"),
    ],
)
def test_a_bad_obstacle_is_refused_naming_its_field(tmp_path, obstacle, field) -> None:
    folder = tmp_path / "world"
    shutil.copytree(PILLARS, folder)
    path = folder / "factory.json"
    doc = json.loads(path.read_text())
    doc["obstacles"].append(obstacle)
    path.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=rf"factory.json: {re.escape(field)}: expected"):
        load_world(directory=folder)


def test_steps_are_one_entry_each_in_the_table() -> None:
    from syndicate.paths import STEP_KINDS

    assert set(STEP_KINDS) == {"about", "spin", "line"}
    line = CarryStep("line", None, 2.0)
    assert line.motion(Pose(1.0, 1.0, 0.5)) == ((0.0, 1.0), Pose(1.0, 2.0, 0.5))


def test_a_pillar_on_the_rib_road_is_refused_before_the_run(tmp_path) -> None:
    # The rib road runs along the link corridor at y = 1.3 m; a post on it, in the corridor
    # (where the carry's planner would pass it), would stop the rib-carrier mid-run.
    post = {"name": "post-1", "polygon_m": [[13.0, 1.2], [13.2, 1.2], [13.2, 1.4], [13.0, 1.4]]}
    problems = _refused(tmp_path, lambda d: d["obstacles"].append(post))
    (msg,) = [p for p in problems if "post-1" in p]
    assert msg.startswith("lane: the rib road: meets the obstacle post-1 at (13.")


def test_a_post_on_the_corridor_row_is_refused_before_the_run(tmp_path) -> None:
    # The default floor: every robot's way from the parking lot toward the station runs
    # along Corridor3 at y = -1.0 m; a post there would stop them all.
    folder = tmp_path / "world"
    folder.mkdir()
    doc = json.loads((ROOT / "syndicate" / "data" / "factory.json").read_text())
    post = [[14.0, -1.1], [14.2, -1.1], [14.2, -0.9], [14.0, -0.9]]
    doc["obstacles"] = [{"name": "post-1", "polygon_m": post}]
    (folder / "factory.json").write_text(json.dumps(doc))
    problems = [str(p) for p in check_world(load_world(directory=folder), KINDS)[1]]
    assert problems == ["lane corridor_y: meets the obstacle post-1 at (14.10, -1.00) m"]


def test_turns_in_place_are_merged_only_where_the_one_sweeps_what_the_two_did() -> None:
    from syndicate.paths import _merged

    start = Pose(1.0, 1.0, 0.0)
    small = [CarryStep("spin", theta=math.radians(30)), CarryStep("spin", theta=math.radians(60))]
    assert _merged(start, small) == [small[1]]
    # +100 then +100 degrees: as one turn to 200 degrees it would go -160, the other way.
    large = [CarryStep("spin", theta=math.radians(100)), CarryStep("spin", theta=math.radians(200))]
    assert _merged(start, large) == large
    back = [CarryStep("spin", theta=math.radians(30)), CarryStep("spin", theta=0.0)]
    assert _merged(start, back) == back  # there and back: not one turn of nothing
