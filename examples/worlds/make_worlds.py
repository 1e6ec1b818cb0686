"""Writes the example worlds in this folder: other ladders, rosters and factories.

Each world is a folder of the files ``syndicate demo --world DIR`` reads
(``wing_ladder.json``, ``factory.json``, ``roster.json``; a file a folder lacks
is the default one). The folders are committed; this script is how they were
made, so that a user can make a world of their own the same way:

    python examples/worlds/make_worlds.py        # rewrites the folders beside it
    syndicate demo --world examples/worlds/seven-ribs

The ladders follow the default one's construction from its CAD model: the
ribs spaced evenly along the spars, tapering linearly toward the smaller
end, each 8 mm longer than its fastener holes at either end, the posts 0.5
mm clear of the rib's face on its inner side, the first rib flipped so that
both end ribs sit outside their posts. The factories leave out ``lanes`` and
``routes``: the task library derives them from the geometry.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "syndicate" / "data"

FRONT = {"y_m": -0.4575, "theta_deg": 0.8}
REAR = {"y_m": 0.4625, "theta_deg": -0.6}
WIDTH, POST_R, RIB_END, POST_GAP = 0.08, 0.02, 0.008, 0.0005
T_FRONT, T_REAR = 0.034, 0.026


def ladder(ribs: int, spar_length: float = 3.3, overhang: float = 0.2, apart: float = 0.92) -> dict:
    """A wing ladder of ``ribs`` ribs on spars of ``spar_length`` m (the CAD origin at the
    centre of the first rib, ``overhang`` m of spar beyond each end rib... but the last),
    the spars' centres ``apart`` m from each other (the default's 0.92)."""
    shift = (apart - (REAR["y_m"] - FRONT["y_m"])) / 2
    front = {**FRONT, "y_m": round(FRONT["y_m"] - shift, 4)}
    rear = {**REAR, "y_m": round(REAR["y_m"] + shift, 4)}
    span = spar_length - 2 * overhang - 0.03  # the first rib to the last
    xs = [round(span * i / (ribs - 1), 4) for i in range(ribs)]
    centre = spar_length / 2 - overhang

    def face(spar: dict, x: float, sign: float) -> float:
        """The y of a spar's inner face at x (sign +1: the face toward +y)."""
        y = spar["y_m"] + math.tan(math.radians(spar["theta_deg"])) * (x - centre)
        return y + sign * WIDTH / 2

    doc_ribs, front_posts, rear_posts = [], [], []
    for i, x in enumerate(xs):
        flipped = i == 0
        side = 1.0 if flipped else -1.0  # the posts' side of the rib
        y_front = face(front, x, +1) + POST_R
        y_rear = face(rear, x, -1) - POST_R
        front_posts.append(
            {
                "name": f"post-f{i + 1}",
                "x_m": round(x + side * (T_FRONT / 2 + POST_GAP + POST_R), 4),
                "y_m": round(y_front, 4),
                "radius_m": POST_R,
            }
        )
        rear_posts.append(
            {
                "name": f"post-r{i + 1}",
                "x_m": round(x + side * (T_REAR / 2 + POST_GAP + POST_R), 4),
                "y_m": round(y_rear, 4),
                "radius_m": POST_R,
            }
        )
        doc_ribs.append(
            {
                "name": f"rib-{i + 1}",
                "kind": "rib",
                "station": i + 1,
                "flipped": flipped,
                "length_m": round(y_rear - y_front + 2 * RIB_END, 4),
                "thickness_front_m": T_FRONT,
                "thickness_rear_m": T_REAR,
                "pose_cad": {"x_m": x, "y_m": round((y_front + y_rear) / 2, 4), "theta_deg": 0.0},
                "holes_cad": [
                    {"x_m": x, "y_m": round(y_front, 4)},
                    {"x_m": x, "y_m": round(y_rear, 4)},
                ],
            }
        )
    spars = [
        {
            "name": name,
            "kind": "spar",
            "length_m": spar_length,
            "width_m": WIDTH,
            "pose_cad": {"x_m": centre, **pose},
            "posts_cad": posts,
        }
        for name, pose, posts in (
            ("front-spar", front, front_posts),
            ("rear-spar", rear, rear_posts),
        )
    ]
    return {
        "description": f"A wing ladder of {ribs} ribs on {spar_length} m spars "
        "(examples/worlds/make_worlds.py).",
        "units": "lengths in m, angles in deg (each key names its unit)",
        "spars": spars,
        "ribs": doc_ribs,
    }


def factory(ribs: int, spar_length: float = 3.3) -> dict:
    """The default factory floor with depot slots for every part, and no hand-set lanes or
    routes (derived from the geometry). Longer spars lie higher in the depot (clear of its
    staging row) and are built further into the station."""
    doc = json.loads((DATA / "factory.json").read_text())
    doc.pop("lanes")
    doc.pop("routes")
    doc["description"] = "The default floor, its lanes and routes derived from the geometry."
    longer = spar_length > 3.3
    y = 3.0 + max(0.0, (spar_length - 3.3) / 2 - 0.5)
    # A longer spar turned level in the depot needs the room between the other spar and
    # the rib racks: the spars lie further west, the racks further east.
    slots = {
        "front-spar": {"x_m": 0.9 if longer else 1.2, "y_m": y, "theta_deg": -89.2},
        "rear-spar": {"x_m": 2.2 if longer else 2.6, "y_m": y, "theta_deg": 89.4},
    }
    rack_x = 6.6 if longer else 6.25
    doc["station"]["cad_origin"]["x_m"] = 14.0 - max(0.0, spar_length - 3.3)
    # The ribs on racks in a column, evenly over the depot's height.
    gap = min(1.0, 4.8 / max(1, ribs - 1))
    for i in range(ribs):
        slots[f"rib-{i + 1}"] = {"x_m": rack_x, "y_m": round(1.0 + i * gap, 3), "theta_deg": 90.0}
    doc["depot"]["slots"] = slots
    return doc


def roster(spar_carriers: int = 5, rib_carriers: int = 1) -> dict:
    doc = json.loads((DATA / "roster.json").read_text())
    doc["robots"][0]["count"] = spar_carriers
    doc["robots"][1]["count"] = rib_carriers
    ribs = "a rib-carrier" if rib_carriers == 1 else f"{rib_carriers} rib-carriers"
    doc["description"] = f"{spar_carriers} spar-carriers, {ribs} and a rib-catcher."
    return doc


def write(name: str, **files: dict) -> None:
    folder = HERE / name
    folder.mkdir(exist_ok=True)
    for fname, doc in files.items():
        (folder / f"{fname}.json").write_text(json.dumps(doc, indent=2) + "\n")


FLOOR_RIBS = 3  # the floor worlds' ladder: what they show is the floor (and it runs sooner)


def mirrored_factory(ribs: int = FLOOR_RIBS) -> dict:
    """The station on the other side of the depot: the default floor mirrored in x."""
    doc = factory(ribs)
    width = 20.0

    def mx(x: float) -> float:
        return round(width - x, 4)

    for region in doc["regions"].values():
        region["polygon_m"] = [[mx(x), y] for x, y in reversed(region["polygon_m"])]
    for lot in doc["parking_lots"].values():
        lot["first_m"] = [mx(lot["first_m"][0]), lot["first_m"][1]]
        lot["direction_m"] = [-lot["direction_m"][0], lot["direction_m"][1]]
    for slot in doc["depot"]["slots"].values():
        slot["x_m"] = mx(slot["x_m"])
        slot["theta_deg"] = round(180.0 - slot["theta_deg"], 4)
    # The ladder keeps its orientation (its larger end west), inside the station.
    doc["station"]["cad_origin"]["x_m"] = 2.9
    doc["description"] = "The default floor mirrored: the station west of the depot."
    return copy.deepcopy(doc)


def lot_far_side(ribs: int = FLOOR_RIBS) -> dict:
    """The parking lot on the far side of the depot and the station: the default floor
    mirrored in y, the ladder kept as it is, so that its rear spar faces the lot."""
    doc = factory(ribs)
    top = 6.0

    def my(y: float) -> float:
        return round(top - y, 4)

    for region in doc["regions"].values():
        region["polygon_m"] = [[x, my(y)] for x, y in reversed(region["polygon_m"])]
    for lot in doc["parking_lots"].values():
        lot["first_m"] = [lot["first_m"][0], my(lot["first_m"][1])]
        lot["direction_m"] = [lot["direction_m"][0], -lot["direction_m"][1]]
        lot["theta_deg"] = round(-lot["theta_deg"], 4)
    for slot in doc["depot"]["slots"].values():
        slot["y_m"] = my(slot["y_m"])
        slot["theta_deg"] = round(-slot["theta_deg"], 4)
    doc["station"]["cad_origin"]["y_m"] = my(doc["station"]["cad_origin"]["y_m"])
    doc["description"] = "The default floor with the parking lot on the far side."
    return doc


def corner(ribs: int = FLOOR_RIBS) -> dict:
    """The link corridor turns a corner: east from the depot to an intersection, then
    north up a second corridor to the station, which lies north-east of the depot (above
    the depot's height). The corridor from the parking lot passes under the corner by a
    second intersection and leads up the station's far side. The rib road and the carries
    turn the corner; nothing of the link is straight from the depot to the station."""
    doc = factory(ribs)
    up = 7.0  # the station's floor lies this far north of the depot's
    regions = doc["regions"]
    regions["Corridor1"]["polygon_m"] = [[8.1, 0.9], [13.9, 0.9], [13.9, 4.4], [8.1, 4.4]]
    regions["Intersection2"] = {
        "kind": "intersection",
        "polygon_m": [[14, 0.9], [22, 0.9], [22, 4.4], [14, 4.4]],
    }
    regions["Corridor4"] = {
        "kind": "corridor",
        "polygon_m": [[14, 4.5], [22, 4.5], [22, up - 0.1], [14, up - 0.1]],
    }
    regions["Station1"]["polygon_m"] = [[14, up], [22, up], [22, up + 6], [14, up + 6]]
    regions["Intersection1"]["polygon_m"] = [[8.1, -1.7], [13.9, -1.7], [13.9, 0.8], [8.1, 0.8]]
    regions["Corridor3"]["polygon_m"] = [[14, -1.7], [22, -1.7], [22, 0.8], [14, 0.8]]
    regions["Parking1"]["polygon_m"] = [[0, -3.4], [22, -3.4], [22, -1.8], [0, -1.8]]
    doc["connections"] = [
        ["Depot1", "Corridor1"],
        ["Corridor1", "Intersection2"],
        ["Intersection2", "Corridor4"],
        ["Corridor4", "Station1"],
        ["Parking1", "Corridor2"],
        ["Parking1", "Corridor3"],
        ["Corridor2", "Intersection1"],
        ["Corridor3", "Intersection1"],
        ["Intersection1", "Corridor1"],
        ["Corridor2", "Depot1"],
        ["Corridor3", "Intersection2"],
    ]
    doc["station"]["cad_origin"]["x_m"] = 16.0
    doc["station"]["cad_origin"]["y_m"] += up
    doc["description"] = (
        "The link corridor turns a corner through an intersection: the station lies "
        "north-east of the depot."
    )
    return doc


def corner_south(ribs: int = FLOOR_RIBS) -> dict:
    """``corner`` mirrored across the depot's middle (y = 3 m): the station south of the
    depot, the parking lot north; the ladder built the other way round (its span along
    -x, turned a half on loading), so that its rear spar lies away from the corner. Not
    written as a folder (the suite checks it; a run: docs/worlds.md)."""
    doc = corner(ribs)

    def y(v: float) -> float:
        return round(6.0 - v, 4)

    for region in doc["regions"].values():
        region["polygon_m"] = [[x, y(v)] for x, v in region["polygon_m"]][::-1]
    for slot in doc["depot"]["slots"].values():
        slot["y_m"], slot["theta_deg"] = y(slot["y_m"]), -slot["theta_deg"]
    for lot in doc["parking_lots"].values():
        lot["first_m"][1] = y(lot["first_m"][1])
        lot["theta_deg"] = -lot["theta_deg"]
    origin = doc["station"]["cad_origin"]
    span = 3.3 - 2 * 0.2 + 0.2  # the first rib to the spars' far end
    origin.update(x_m=origin["x_m"] + span, y_m=y(origin["y_m"]), theta_deg=180.0)
    doc["description"] = "corner mirrored: the station south of the depot, the ladder reversed."
    return doc


def far_station(further: float = 15.0, ribs: int = FLOOR_RIBS) -> dict:
    """The station ``further`` m further east than the default's, behind a link corridor of
    19 m: every trip to it is long (a carry takes minutes), and the corridor from the
    parking lot runs on beside it."""
    doc = factory(ribs)
    regions = doc["regions"]
    x0 = 12.0 + further
    regions["Station1"]["polygon_m"] = [[x0, 0], [x0 + 8, 0], [x0 + 8, 6], [x0, 6]]
    regions["Corridor1"]["polygon_m"] = [[8.1, 0.9], [x0 - 0.1, 0.9], [x0 - 0.1, 5.9], [8.1, 5.9]]
    regions["Corridor3"]["polygon_m"] = [[12, -1.7], [x0 + 8, -1.7], [x0 + 8, -0.1], [12, -0.1]]
    doc["station"]["cad_origin"]["x_m"] = 14.0 + further
    doc["description"] = f"The station {further:g} m further from the depot than the default's."
    return doc


def pillars(further: float = 15.0, ribs: int = FLOOR_RIBS) -> dict:
    """Pillars in the link corridor (the station ``further`` m further east): one low, near
    the depot, one rack against the corridor's far wall, one more by that wall. No straight
    row passes them all: the spars' groups are carried on paths planned over the free floor,
    above the first pillar, then across and below the rack. The rib-carrier's road runs
    along the corridor's near edge, clear of them."""
    doc = far_station(further, ribs)
    doc["obstacles"] = [
        {"name": "pillar-1", "polygon_m": [[10.0, 1.85], [10.4, 1.85], [10.4, 3.4], [10.0, 3.4]]},
        {"name": "rack-1", "polygon_m": [[14.5, 3.9], [14.9, 3.9], [14.9, 5.9], [14.5, 5.9]]},
        {"name": "pillar-2", "polygon_m": [[12.2, 5.3], [12.5, 5.3], [12.5, 5.6], [12.2, 5.6]]},
    ]
    doc["description"] = (
        "Pillars and a rack in a long link corridor: no straight row passes them; the carries "
        "are planned over the free floor."
    )
    return doc


def quarter_turned(doc: dict, k: int = 1) -> dict:
    """``doc`` (a factory) turned by ``k`` quarter turns counter-clockwise about the origin:
    with ``k = 1`` the station lies north of the depot and the ladder runs along y."""

    def point(x: float, y: float) -> list[float]:
        for _ in range(k % 4):
            x, y = -y, x
        return [x, y]

    def pose(p: dict) -> dict:
        x, y = point(p["x_m"], p["y_m"])
        return {"x_m": x, "y_m": y, "theta_deg": p.get("theta_deg", 0.0) + 90.0 * k}

    doc = json.loads(json.dumps(doc))
    for region in doc["regions"].values():
        region["polygon_m"] = [point(*c) for c in region["polygon_m"]]
    for o in doc.get("obstacles", []):
        o["polygon_m"] = [point(*c) for c in o["polygon_m"]]
    for lot in doc["parking_lots"].values():
        lot["first_m"] = point(*lot["first_m"])
        lot["direction_m"] = point(*lot["direction_m"])
        lot["theta_deg"] = lot.get("theta_deg", 0.0) + 90.0 * k
    doc["depot"]["slots"] = {n: pose(p) for n, p in doc["depot"]["slots"].items()}
    doc["station"]["cad_origin"] = pose(doc["station"]["cad_origin"])
    return doc


def turned(ribs: int = FLOOR_RIBS) -> dict:
    """The default floor turned a quarter: the station north of the depot, the ladder's
    span along y, the parking lot east of both."""
    doc = quarter_turned(factory(ribs))
    doc["description"] = "The default floor turned 90 degrees: the station north of the depot."
    return doc


def narrow_link(margin: float = 0.1, ribs: int = FLOOR_RIBS) -> dict:
    """The 5-rib floor with a link corridor ``margin`` m wider than the widest group
    carried through it (the rear spar and its carriers side by side, 0.71 m): too narrow
    for a carry beside the rib road, so the road is shared in time (the first rib is
    fetched once the spars are carried). The rib racks stand higher in the depot than the
    default's, so that the groups' rows (the corridor's) pass below them."""
    doc = factory(ribs)
    for i in range(ribs):
        doc["depot"]["slots"][f"rib-{i + 1}"]["y_m"] = round(2.0 + 0.9 * i, 3)
    top = round(0.9 + 0.71 + margin, 4)
    doc["regions"]["Corridor1"]["polygon_m"] = [[8.1, 0.9], [11.9, 0.9], [11.9, top], [8.1, top]]
    doc["description"] = f"A link corridor {margin:g} m wider than the widest carried group."
    return doc


def ten_pillars() -> dict:
    """The pillars world with seven more (ten obstacles): posts in the link corridor, one
    in a corner of the depot. The layout benchmark's cluttered floor; not an example run."""
    doc = pillars(further=6.0, ribs=5)  # the default ladder's five racks

    def post(n: int, x: float, y: float, side: float) -> dict:
        corners = [[x, y], [x + side, y], [x + side, y + side], [x, y + side]]
        return {"name": f"pillar-{n}", "polygon_m": corners}

    doc["obstacles"] += [
        post(3, 16.6, 2.4, 0.3),
        post(4, 8.6, 5.3, 0.3),
        post(5, 16.9, 5.3, 0.3),
        post(6, 11.6, 3.0, 0.25),
        post(7, 13.5, 2.2, 0.25),
        post(8, 0.3, 5.4, 0.3),
        post(9, 15.8, 1.9, 0.25),
    ]
    doc["description"] = "Ten pillars and racks on the floor: the layout benchmark's clutter."
    return doc


def main() -> None:
    write("three-ribs", wing_ladder=ladder(3), factory=factory(3))
    write("seven-ribs", wing_ladder=ladder(7), factory=factory(7))
    write(
        "long-spars",
        wing_ladder=ladder(5, spar_length=4.6),
        factory=factory(5, 4.6),
        roster=roster(7),
    )
    write("more-carriers", roster=roster(7, 2), factory=factory(5))
    # The floor worlds: a three-rib ladder on each (what they show is the floor).
    floors = {
        "mirrored": mirrored_factory(),
        "corner": corner(),
        "lot-far-side": lot_far_side(),
        "pillars": pillars(),  # and the station far from the depot: 19 m of corridor
        "turned": turned(),
        "narrow-link": narrow_link(),
    }
    for name, floor in floors.items():
        write(name, wing_ladder=ladder(FLOOR_RIBS), factory=floor)
    # A short ladder, its spars close: 2.4 m spars 0.75 m apart (the default's: 3.3 m,
    # 0.92 m), 3 ribs 0.985 m apart. At 0.7 m the rib-carrier's way in meets a front
    # carrier, and at 2 m no hold on the rear spar is clear of the catcher: both refused
    # by the check (tests/syndicate/test_worlds.py).
    write(
        "short-close", wing_ladder=ladder(3, spar_length=2.4, apart=0.75), factory=factory(3, 2.4)
    )


if __name__ == "__main__":
    main()
