"""The world data: the wing ladder's geometry, the factory floor, the roster, and their errors."""

from __future__ import annotations

import itertools
import json
import math

import pytest

from simulator import DataError
from syndicate.world import _data, load_factory, load_ladder, load_world


def test_the_ladder_is_two_spars_and_five_tapered_ribs_from_the_cad_origin() -> None:
    lad = load_ladder()
    assert [s.name for s in lad.spars] == ["front-spar", "rear-spar"]
    assert len(lad.ribs) == 5
    first, last = lad.ribs[0], lad.ribs[-1]
    # The CAD origin is the centre of the rib at the larger end.
    assert (first.pose.x, first.pose.y) == (0.0, 0.0)
    assert first.length > last.length  # it tapers
    lengths = [r.length for r in lad.ribs]
    assert lengths == sorted(lengths, reverse=True)
    ys = [r.pose.y for r in lad.ribs]
    assert len(set(ys)) == 5  # rib centres are not on one line
    # Roughly equal spacing, one rib at each end of the spar.
    xs = [r.pose.x for r in lad.ribs]
    gaps = [b - a for a, b in itertools.pairwise(xs)]
    assert max(gaps) / min(gaps) < 1.2
    spar = lad.spars[0]
    assert (
        xs[0] <= spar.pose.x - spar.length / 2 + 0.25
        and xs[-1] >= spar.pose.x + spar.length / 2 - 0.25
    )


def test_every_rib_on_the_same_side_of_its_posts_but_one_flipped_end_rib() -> None:
    lad = load_ladder()
    posts = {p.name: p for s in lad.spars for p in s.posts}
    sides = []
    for i, rib in enumerate(lad.ribs):
        post = posts[f"post-f{i + 1}"]
        sides.append(math.copysign(1, rib.pose.x - post.x))
        # Its fastener holes line up with its two posts (chordwise).
        assert rib.holes[0][1] == pytest.approx(posts[f"post-f{i + 1}"].y)
        assert rib.holes[1][1] == pytest.approx(posts[f"post-r{i + 1}"].y)
    assert sides == [-1, 1, 1, 1, 1]
    assert [r.flipped for r in lad.ribs] == [True, False, False, False, False]
    # So both end ribs sit outside their posts.
    assert lad.ribs[0].pose.x < posts["post-f1"].x and lad.ribs[-1].pose.x > posts["post-f5"].x


def test_the_factory_floor_and_the_roster() -> None:
    w = load_world()
    names = [m.name for m in w.roster]
    assert names == [*(f"spar-carrier-{i}" for i in range(1, 6)), "rib-carrier-1", "rib-catcher-1"]
    assert all(w.factory.region_of(m.home.x, m.home.y) == "Parking1" for m in w.roster)
    for p in (*w.ladder.spars, *w.ladder.ribs):
        slot = w.factory.slots[p.name]
        assert w.factory.region_of(slot.x, slot.y) == "Depot1"
        turned = slot.theta - w.factory.assembled(p).theta  # ninety degrees from assembled
        assert abs(abs(math.remainder(turned, 2 * math.pi)) - math.pi / 2) < 1e-9
    spot = w.factory.assembled(w.ladder.ribs[0])
    assert w.factory.region_of(spot.x, spot.y) == "Station1"
    kinds = {r.kind for r in w.factory.regions.values()}
    assert kinds == {"depot", "station", "parking", "corridor", "intersection"}


def edited(tmp_path, name: str, change) -> str:
    doc = json.loads(_data(name).read_text())
    change(doc)
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return str(p)


def test_regions_that_intersect_are_refused(tmp_path) -> None:
    def overlap(doc):
        doc["regions"]["Corridor1"]["polygon_m"] = [[7, 1], [12, 1], [12, 5], [7, 5]]

    path = edited(tmp_path, "factory.json", overlap)
    with pytest.raises(DataError, match=r"regions\.Corridor1 and regions\.Depot1 intersect"):
        load_factory(path)


def test_bad_fields_are_named(tmp_path) -> None:
    path = edited(
        tmp_path, "factory.json", lambda d: d["regions"]["Depot1"].update(kind="warehouse")
    )
    with pytest.raises(DataError, match=r"factory\.json: regions\.Depot1\.kind: expected one of"):
        load_factory(path)
    path = edited(tmp_path, "factory.json", lambda d: d["depot"]["slots"].pop("rib-3"))
    with pytest.raises(DataError, match=r"depot\.slots\.rib-3: missing"):
        load_world(factory=path)
    path = edited(tmp_path, "wing_ladder.json", lambda d: d["ribs"][2].update(length_m=-1))
    with pytest.raises(
        DataError, match=r"wing_ladder\.json: ribs\[2\]\.length_m: expected a number > 0"
    ):
        load_ladder(path)


def test_a_seed_places_the_parts_off_their_slots_the_same_way_each_time() -> None:
    world = load_world()

    def poses(seed):
        return {p["name"]: p["pose"] for p in world.scenario(seed=seed)["parts"]}

    nominal, one, again, two = poses(None), poses(1), poses(1), poses(2)
    assert one == again and one != two
    for name, p in one.items():
        slot = world.factory.slots[name]
        assert (p["x_m"], p["y_m"]) != (slot.x, slot.y)
        assert abs(p["x_m"] - slot.x) <= 0.003 and abs(p["y_m"] - slot.y) <= 0.003
        assert abs(p["theta_deg"] - math.degrees(slot.theta)) <= 0.2
        assert nominal[name]["x_m"] == slot.x
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        world.scenario(seed=-3)


@pytest.mark.parametrize(
    ("name", "change", "message"),
    [
        # an implausible value: a 3,300 m spar (a unit slip)
        (
            "wing_ladder.json",
            lambda d: d["spars"][0].update(length_m=3300),
            r"spars\[0\]\.length_m: expected a number within \+-50 \(implausible\)",
        ),
        # a part placed a million metres off
        (
            "factory.json",
            lambda d: d["depot"]["slots"]["rib-1"].update(x_m=1e9),
            r"depot\.slots\.rib-1\.x_m: expected a number within",
        ),
        # a count of 2.7 does not silently become 2
        (
            "roster.json",
            lambda d: d["robots"][0].update(count=2.7),
            r"robots\[0\]\.count: expected a whole number, got 2\.7",
        ),
        # null where a list belongs: named, not a bare TypeError
        (
            "wing_ladder.json",
            lambda d: d.update(ribs=None),
            r"wing_ladder\.json: document\.ribs: expected a list, got None",
        ),
        # an unknown key, with the nearest known one suggested
        (
            "wing_ladder.json",
            lambda d: d["ribs"][0].update(lenght_m=0.8),
            r"ribs\[0\]\.lenght_m: unknown key \(did you mean 'length_m'\?\)",
        ),
        # one convention for angles: degrees in files, and the other refused
        (
            "factory.json",
            lambda d: d["station"]["cad_origin"].update(theta_rad=0.1),
            r"station\.cad_origin\.theta_rad: unknown key \(did you mean 'theta_deg'\?\)",
        ),
        # an unknown robot kind, found when the roster is read
        (
            "roster.json",
            lambda d: d["robots"][0].update(kind="spar-carier"),
            r"roster\.json: robots\[0\]\.kind: expected one of diff-drive, rib-carrier, "
            r"rib-catcher, spar-carrier, got 'spar-carier'",
        ),
        # a rib station beyond the ladder's ribs
        (
            "wing_ladder.json",
            lambda d: d["ribs"][0].update(station=99),
            r"ribs\[\]\.station: expected each of 1\.\.5 once",
        ),
    ],
)
def test_implausible_or_mistyped_world_data_is_named(tmp_path, name, change, message) -> None:
    path = edited(tmp_path, name, change)
    which = {"wing_ladder.json": "ladder", "factory.json": "factory", "roster.json": "roster"}
    with pytest.raises(DataError, match=message):
        load_world(**{which[name]: path})
