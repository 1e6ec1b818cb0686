"""Worlds other than the default, from data alone: assembled without a collision, or refused.

Each example world (``examples/worlds``) runs as a user runs it, ``syndicate demo --world
DIR`` in lockstep (the one-process placement: the process boundary is not what is tested
here, but for one world run as separate processes), and must finish with every rib in
place within 1 mm and no unintended collision. Worlds that cannot work are refused
before any process starts, naming the place; a run that collides says who and where, and
exits non-zero.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from shapely.ops import unary_union

from simulator.model import load_kinds
from syndicate.fleet import holds
from syndicate.layout import group_parts, layout, link_regions
from syndicate.precheck import check_world
from syndicate.world import load_world
from tests.conftest import ROOT
from tests.world_runs import EXAMPLES, PLANNED

WORLDS = ROOT / "examples" / "worlds"
KINDS = load_kinds()


def demo(*args: str, timeout: float = 900) -> tuple[int, str, str]:
    p = subprocess.run(
        [sys.executable, "-m", "syndicate.cli", "demo", "--placement", "one", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    print(p.stdout[-4000:], p.stderr[-4000:])
    return p.returncode, p.stdout, p.stderr


def run_world(folder: Path, tmp: Path, *extra: str) -> tuple[int, dict]:
    report = tmp / "report.json"
    code, _, _ = demo("--world", str(folder), "--report", str(report), *extra)
    return code, json.loads(report.read_text())


def world_copy(tmp: Path, name: str) -> Path:
    out = tmp / name
    shutil.copytree(WORLDS / name, out)
    return out


def edit(path: Path, change) -> None:
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


def test_the_example_worlds_are_what_they_say() -> None:
    three = load_world(directory=WORLDS / "three-ribs")
    seven = load_world(directory=WORLDS / "seven-ribs")
    long = load_world(directory=WORLDS / "long-spars")
    more = load_world(directory=WORLDS / "more-carriers")
    mirrored = load_world(directory=WORLDS / "mirrored")
    corner = load_world(directory=WORLDS / "corner")
    lot = load_world(directory=WORLDS / "lot-far-side")
    pillars = load_world(directory=WORLDS / "pillars")
    turned = load_world(directory=WORLDS / "turned")
    assert len(three.ladder.ribs) == 3 and len(seven.ladder.ribs) == 7
    assert all(len(holds(s.length)) == 3 for s in long.ladder.spars)
    carriers = [m for m in more.roster if m.kind == "spar-carrier"]
    assert len(carriers) == 2 + sum(len(holds(s.length)) for s in more.ladder.spars) + 1
    f = mirrored.factory
    assert f.regions[f.station].polygon.centroid.x < f.regions[f.depot].polygon.centroid.x
    # corner's link turns a corner: no corridor joins the depot to the station, and the
    # rib road runs along the first, up the second, into the station.
    c = corner.factory
    assert link_regions(c) == ["Corridor1", "Intersection2", "Corridor4"]
    assert c.regions[c.station].polygon.bounds[1] > c.regions[c.depot].polygon.bounds[3]
    lay = layout(corner, KINDS)
    (_, y0), (x1, y1), (x2, y2) = lay.road
    assert y0 == y1 < c.regions["Corridor1"].polygon.bounds[3] and x1 == x2
    assert y2 == lay.lanes["rib_road_y"] > c.regions[c.station].polygon.bounds[1]
    # lot-far-side's parking lot lies beyond the rear spar, the station's far side.
    g = lot.factory
    rear = lot.factory.assembled(next(s for s in lot.ladder.spars if s.name == "rear-spar"))
    parking = g.regions["Parking1"].polygon.centroid.y
    assert parking > rear.y > g.regions[g.station].polygon.centroid.y
    # pillars' station is far from the depot: its link corridor is 15 m longer than the
    # default's. Its obstacles stand in that corridor, clear of the rib-carrier's road.
    link = pillars.factory.regions["Corridor1"].polygon
    assert link.bounds[2] - link.bounds[0] == pytest.approx(3.8 + 15)
    assert len(pillars.factory.obstacles) == 3
    assert all(link.contains(g) for g in pillars.factory.obstacles.values())
    # turned's file has the station north of the depot: it is laid out a quarter turned.
    doc = json.loads((WORLDS / "turned" / "factory.json").read_text())
    north = [max(y for _, y in doc["regions"][n]["polygon_m"]) for n in ("Depot1", "Station1")]
    assert north[1] > north[0] + 5 and turned.factory.frame.theta == pytest.approx(math.pi / 2)
    # short-close's spars: 2.4 m long, 0.75 m apart (the default's 3.3 m and 0.92 m).
    short = load_world(directory=WORLDS / "short-close")
    a, b = short.ladder.spars
    assert a.length == b.length == 2.4 and abs(a.pose.y - b.pose.y) == pytest.approx(0.75)
    # narrow-link's link corridor is 10 cm wider than the widest group carried through it
    # (the rear spar and its carriers side by side): the carries share the rib road in time.
    narrow = load_world(directory=WORLDS / "narrow-link")
    link = narrow.factory.regions["Corridor1"].polygon.bounds
    rear = narrow.ladder.part("rear-spar")
    group = unary_union(group_parts(rear, narrow.factory.assembled(rear), KINDS["spar-carrier"]))
    assert link[3] - link[1] == pytest.approx(group.bounds[3] - group.bounds[1] + 0.1, abs=0.01)
    # None of them sets lanes or routes: the task library derives them.
    worlds = (three, seven, long, more, mirrored, corner, lot, pillars, turned, short, narrow)
    for w in worlds:
        assert w.factory.lanes == {} and w.factory.routes == {}
        lay, found = check_world(w, KINDS)
        assert found == [] and lay is not None
        # Only a corridor too narrow for a carry beside the rib road shares the road,
        # and the corner, whose road into the station crosses every way in from below.
        assert lay.road_shared == (w is narrow or w is corner)


def test_the_default_factory_keeps_its_designers_lanes_and_the_derived_ones_agree() -> None:
    default = load_world()
    lay = layout(default, KINDS)
    assert lay.lanes == {**default.factory.lanes, "staging_y": 0.5, "return_row_y": 0.419}
    assert lay.routes == default.factory.routes
    assert lay.derived == ("staging_y", "return_row_y")
    # Derived from the same geometry, the lanes the default's designer set come out
    # within a few centimetres, but for two of the designer's own choices.
    derived = layout(load_world(directory=WORLDS / "more-carriers"), KINDS).lanes
    for lane, given in default.factory.lanes.items():
        if lane not in ("west_mouth_x", "corridor_y"):
            assert derived[lane] == pytest.approx(given, abs=0.025), lane
    assert derived["corridor_y"] == pytest.approx(-0.9)  # Corridor3's middle
    assert derived["west_mouth_x"] > default.factory.lanes["west_mouth_x"]


@pytest.mark.timeout(1600)
@pytest.mark.parametrize("name", EXAMPLES)
def test_a_world_from_data_alone_is_assembled_without_a_collision(name, suite_runs) -> None:
    """Each world's run, two at a time with the suite's other long runs
    (tests/world_runs.py)."""
    world = load_world(directory=WORLDS / name)
    run = suite_runs.result(f"world:{name}")
    code, data = run.code, run.report
    assert code == 0 and data["ok"], data["error"]
    assert data["processes"] == 1
    assert data["unintended_collisions"] == 0 and data["collisions"] == []
    ribs = {r.name for r in world.ladder.ribs}
    assert data["ribs_installed"] == len(ribs)
    # A run the planner led reports each ladder's figures under its station.
    ladder = data["ladders"][world.factory.station] if name in PLANNED else data
    assert set(ladder["rib_errors_mm"]) == ribs
    assert max(ladder["rib_errors_mm"].values()) <= 1.0
    assert max(ladder["rib_errors_deg"].values()) <= 0.1
    for spar in world.ladder.spars:
        assert ladder["spar_errors_mm"][spar.name] <= 1.0
    assert data["max_formation_deviation_mm"] <= 1.0
    assert all(s["state"] == "done" for s in data["per_step"])
    # Every intersection on the way was crossed, one robot at a time, by reservation.
    crossings = {n: v["passages"] for n, v in data["intersections"].items()}
    regions = world.factory.regions
    assert set(crossings) == {n for n, r in regions.items() if r.kind == "intersection"}
    assert all(v >= 1 for v in crossings.values())
    # Each spar is still held at the end by as many carriers as its length needs.
    held: dict[str, int] = {}
    for r in data["robots"]:
        if r["carrying"]:
            held[r["carrying"]] = held.get(r["carrying"], 0) + 1
    assert held == {s.name: len(holds(s.length)) for s in world.ladder.spars}
    # A factory laid out turned says so, and tells its places in the file's frame.
    turned = world.factory.frame.theta != 0.0
    assert ("frame" in data) == turned
    if turned:
        assert data["frame"]["turned_deg"] == -90
    # The spare carriers never left their parking spaces, or came back to them.
    for r in data["robots"]:
        if r["kind"] == "spar-carrier" and not r["carrying"]:
            assert r["workspace"] == "Parking1" and r["free"]


@pytest.mark.timeout(1600)
def test_two_rib_carriers_serve_one_station_in_turn(suite_runs) -> None:
    """more-carriers has a second rib-carrier, and the planner hands the steps down: the
    carriers take the ribs in turn, one picking the next rib while the other inserts, and
    the ladder is done sooner than with one (716.7 s on the default world)."""
    run = suite_runs.result("world:more-carriers")
    code, data = run.code, run.report
    assert code == 0 and data["ok"], data["error"]
    assign = data["plan"]["assignment"]
    turns = [assign[f"Station1:carrier:rib-{k}"] for k in range(1, 6)]
    assert turns == [["rib-carrier-1"], ["rib-carrier-2"]] * 2 + [["rib-carrier-1"]]
    times = data["plan"]["steps"]
    for k in range(1, 5):  # the next rib picked while this one went in
        assert times[f"Station1:fetch_rib:rib-{k + 1}"][0] < times[f"Station1:insert:rib-{k}"][1]
    inserts = [times[f"Station1:insert:rib-{k}"] for k in range(1, 6)]
    assert all(a[1] <= b[0] for a, b in itertools.pairwise(inserts))
    assert data["makespan_s"] < 660.0
    assert not data["plan"]["failed"]


def test_a_parking_lot_too_small_for_the_roster_is_refused_naming_it(tmp_path) -> None:
    folder = world_copy(tmp_path, "three-ribs")
    factory = folder / "factory.json"

    def shorten(d: dict) -> None:  # 14 spaces declared, room for 7
        d["parking_lots"]["Parking1"]["count"] = 14
        d["regions"]["Parking1"]["polygon_m"] = [[0, -3.4], [8, -3.4], [8, -1.8], [0, -1.8]]

    edit(factory, shorten)
    code, _, err = demo("--world", str(folder))
    assert code == 2
    assert "nothing was started" in err
    assert "Parking1: too small for the roster: rib-catcher-1's space (8.20, -2.60) m" in err
    # More robots than spaces: refused by the loader, naming the lot and the roster entry.
    edit(factory, lambda d: d["parking_lots"]["Parking1"].update(count=6))
    code, _, err = demo("--world", str(folder))
    assert code == 2 and "more robots than Parking1's 6 spaces" in err


def test_a_corridor_too_narrow_for_a_carried_spar_is_refused_naming_it(tmp_path) -> None:
    folder = world_copy(tmp_path, "three-ribs")
    edit(
        folder / "factory.json",
        lambda d: d["regions"]["Corridor1"].update(
            polygon_m=[[8.1, 0.9], [11.9, 0.9], [11.9, 1.5], [8.1, 1.5]]
        ),
    )
    code, out, err = demo("--world", str(folder))
    assert code == 2 and "assembling" not in out
    assert "Corridor1 is 0.60 m wide; rear-spar carried through it needs 0.71 m" in err
    assert "Corridor1: too narrow for the rib-carrier's road" in err


def _make_worlds():
    """examples/worlds/make_worlds.py, as a user would run its functions."""
    spec = importlib.util.spec_from_file_location("make_worlds", WORLDS / "make_worlds.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_way_in_over_a_carrier_is_refused_naming_the_rib_and_the_hold(tmp_path) -> None:
    """2.4 m spars 0.7 m apart: the rib-carrier bringing rib-2 in between the spars drives
    over the base of the carrier at the front spar's second hold. Unchecked, the run
    stopped there: FloorBlocked{rib-carrier-1, holders: spar-carrier-4} at (15.73, 2.62)
    m. At 0.75 m apart (examples/worlds/short-close) the way is clear, and it runs."""
    make = _make_worlds()
    folder = tmp_path / "closer"
    folder.mkdir()
    (folder / "wing_ladder.json").write_text(json.dumps(make.ladder(3, 2.4, apart=0.7)))
    (folder / "factory.json").write_text(json.dumps(make.factory(3, 2.4)))
    problems = [str(p) for p in check_world(load_world(directory=folder), KINDS)[1]]
    assert problems == [
        "ladder: the rib-carrier's way in with rib-2 meets the carrier at front-spar hold 1: "
        "the spars 0.70 m apart leave it no room between them (spars further apart, or ribs "
        "placed otherwise) at (15.73, 2.61) m"
    ]
    short = load_world(directory=WORLDS / "short-close")
    assert check_world(short, KINDS)[1] == []


@pytest.mark.timeout(600)
def test_a_shuffle_with_no_hold_clear_of_the_catcher_is_refused_before_the_run(tmp_path) -> None:
    """A short ladder (2 m spars, 0.7 m apart, 3 ribs): at rib-1 the catcher's way meets
    the carrier at the rear spar's first hold, and no other hold on the spar is clear of it
    and of the other carriers. The check says so before any process starts; unchecked,
    the run fails at that very shuffle, as the check said."""
    make = _make_worlds()
    folder = tmp_path / "short-close"
    folder.mkdir()
    (folder / "wing_ladder.json").write_text(json.dumps(make.ladder(3, 2.0, apart=0.7)))
    (folder / "factory.json").write_text(json.dumps(make.factory(3, 2.0)))
    code, out, err = demo("--world", str(folder))
    assert code == 2 and "assembling" not in out
    assert (
        "ladder: no hold on rear-spar (2.00 m) is clear of the rib-catcher's way at rib-1 "
        "and of the carriers holding it, for the carrier at hold 0 to move to"
    ) in err
    code, data = run_world(folder, tmp_path, "--no-check")
    assert code == 1 and not data["ok"]
    assert "no hold on rear-spar is clear of the rib-catcher and the carriers" in data["error"]
    assert data["ribs_installed"] == 0


def test_a_rib_road_across_the_catchers_way_is_refused_before_the_run(tmp_path) -> None:
    """lot-far-side with the rib road set by hand where it used to be derived, on the
    parking lot's side: across the catcher's way behind the rear spar. The run met the
    catcher there mid-run (FloorBlocked{rib-carrier-1, holders: rib-catcher-1} at 478 s);
    the check now says so first."""
    folder = world_copy(tmp_path, "lot-far-side")
    edit(folder / "factory.json", lambda d: d.update(lanes={"rib_road_y_m": 4.6995}))
    code, out, err = demo("--world", str(folder))
    assert code == 2 and "assembling" not in out
    assert "lanes: the rib road at y = 4.70 m meets the rib-catcher's way at rib-1" in err


def test_a_corner_the_rib_road_cannot_turn_before_the_mouth_is_refused_naming_it(
    tmp_path,
) -> None:
    """corner with the way up to the station moved east, past the west mouth: the road
    along the link would have to turn beyond the mouth it leads to."""
    folder = world_copy(tmp_path, "corner")

    def east(d: dict) -> None:
        regions = d["regions"]
        regions["Corridor1"]["polygon_m"] = [[8.1, 0.9], [15.9, 0.9], [15.9, 4.4], [8.1, 4.4]]
        for n in ("Intersection2", "Corridor4"):
            ring = regions[n]["polygon_m"]
            regions[n]["polygon_m"] = [[16.0 if x == 14 else x, y] for x, y in ring]

    edit(folder / "factory.json", east)
    lay, found = check_world(load_world(directory=folder), KINDS)
    assert lay is None
    assert [p.what for p in found if p.place == "layout"] == [
        "no rib road from Depot1 to Station1: along y = 1.30 m from the depot lane "
        "(x = 6.99 m), no column before the mouth at x = 15.11 m turns onto the floor to "
        "the station's edge at y = 7.40 m"
    ]


def test_a_run_that_collides_names_each_pair_and_exits_non_zero(tmp_path) -> None:
    folder = world_copy(tmp_path, "three-ribs")
    # The front spar lies across the depot's staging row, where the carriers drive.
    edit(folder / "factory.json", lambda d: d["depot"]["slots"]["front-spar"].update(y_m=2.2))
    code, _, err = demo("--world", str(folder))
    assert code == 2
    assert "Depot1 staging row: the carriers' row at y = 0.50 m meets front-spar" in err
    code, data = run_world(folder, tmp_path, "--no-check")
    assert code == 1 and not data["ok"]
    assert data["unintended_collisions"] == len(data["collisions"]) >= 1
    first = data["collisions"][0]
    assert {first["a"], first["b"]} & {"front-spar"}
    assert first["b"].startswith("spar-carrier-") or first["a"].startswith("spar-carrier-")
    assert 0.0 < first["x_m"] < 2.0 and 0.0 < first["y_m"] < 1.0 and first["sim_time_s"] > 0
    assert "unintended collision(s): front-spar / spar-carrier-" in data["error"]
    # It stopped at the step the first collision was seen in, as a real cell stops, not
    # hundreds of simulated seconds later at the end of its tasks.
    assert data["error"].endswith("(the run stopped there)")
    assert data["sim_seconds"] - first["sim_time_s"] < 0.1
    assert data["ribs_installed"] == 0
    # The same when the planning layer hands the steps down: it stops before the planner
    # has an account to give, and says so.
    code, planned = run_world(folder, tmp_path, "--no-check", "--planner")
    assert code == 1 and not planned["ok"] and planned.get("plan") is None
    assert planned["collisions"] == data["collisions"]
    assert planned["error"] == data["error"] and planned["ladders_complete"] == 0


def test_the_check_finds_a_missing_spare_and_a_station_nobody_can_reach(tmp_path) -> None:
    assert check_world(load_world(), KINDS)[1] == []  # the default world can work
    roster = tmp_path / "roster.json"
    roster.write_text(
        json.dumps(
            {
                "robots": [
                    {"kind": "spar-carrier", "count": 4},
                    {"kind": "rib-carrier", "count": 1},
                    {"kind": "rib-catcher", "count": 1},
                ],
                "parking_lot": "Parking1",
            }
        )
    )
    _, problems = check_world(load_world(directory=tmp_path), KINDS)
    assert [str(p) for p in problems] == [
        "roster: no spare spar-carrier: at rib-2 the catcher's way meets the carrier at "
        "rear-spar's hold 0, and a shuffle needs one (4 spar-carriers hold the spars, the "
        "roster has 4) at (14.63, 3.82) m"
    ]
    roster.unlink()
    factory = tmp_path / "factory.json"
    shutil.copy(ROOT / "syndicate" / "data" / "factory.json", factory)
    edit(
        factory,
        lambda d: d.update(connections=[c for c in d["connections"] if "Station1" not in c]),
    )
    _, problems = check_world(load_world(directory=tmp_path), KINDS)
    assert any(str(p).startswith("Station1: not connected to Parking1") for p in problems)
