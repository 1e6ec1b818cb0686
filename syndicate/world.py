"""The system's world: the wing ladder, the factory floor and the roster, from data files.

- ``data/wing_ladder.json``: two spars with posts and five tapered ribs with
  fastener holes; every part's frame an offset (``pose_cad``) from the CAD
  origin, the centre of the rib at the larger end.
- ``data/factory.json``: regions (depot, station, parking lots, corridors,
  intersections) with the graph of their connections, the parking lots
  (first space, direction, count), where each part lies in the depot (rotated
  ninety degrees from its assembled orientation) and where the ladder's CAD
  origin is in the station. No two regions may intersect.
- ``data/roster.json``: how many robots of each kind; names derive from the
  kind (``spar-carrier-1``); each starts in a parking space.

Everything is validated on load; errors name the file and the field. The
workspaces of the planning layer are the regions (:attr:`Factory.regions`).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from shapely.geometry import Polygon

from simulator.geometry import Pose
from simulator.model import DataError, Reader, load_json, load_kinds

REGION_KINDS = ("depot", "station", "parking", "corridor", "intersection")
LANES = (
    "corridor_y",  # Parking1 <-> the station, through Intersection1
    "depot_lane_x",  # the rib-carrier's lane beside the rib racks
    "rib_road_y",  # the rib-carrier's road from the depot to the station
    "west_mouth_x",  # where a rib enters between the spars from -x (the flipped end rib)
    "east_mouth_x",  # ... and from +x (the others)
    "outer_column_x",  # up the station's far side to the rows behind the rear spar
    "carrier_row_y",  # behind the rear spar's carriers: a shuffled carrier's row
    "catcher_row_y",  # behind that: the rib-catcher's row
)  # and "staging_y": the depot's row below its parts (derived when not given)


# Plausibility bounds (m): a part longer than this, or placed farther than this from its
# reference, is a typo (a 3,300 m spar), not a design.
MAX_PART_M = 50.0
IDENTITY = Pose(0.0, 0.0, 0.0)  # a frame that is the file's own
MAX_FLOOR_M = 1000.0


def _data(name: str) -> Path:
    return Path(str(resources.files("syndicate") / "data" / name))


@dataclass(frozen=True)
class Post:
    name: str
    x: float  # m, CAD frame
    y: float
    radius: float


@dataclass(frozen=True)
class Spar:
    name: str
    length: float
    width: float
    pose: Pose  # in the CAD frame
    posts: tuple[Post, ...]

    def shapes(self) -> list[dict]:
        """The spar and its posts as simulator shapes, in the spar's own frame."""
        out = [{"box": {"center_m": [0.0, 0.0], "size_m": [self.length, self.width]}}]
        for p in self.posts:
            local = self.pose.relative(Pose(p.x, p.y, 0.0))
            out.append({"circle": {"center_m": [local.x, local.y], "radius_m": p.radius}})
        return out


@dataclass(frozen=True)
class Rib:
    name: str
    station: int
    flipped: bool
    length: float
    thickness_front: float
    thickness_rear: float
    pose: Pose  # in the CAD frame
    holes: tuple[tuple[float, float], ...]  # CAD frame

    def shapes(self) -> list[dict]:
        """The tapered rib (thicker at the front spar) as a simulator polygon, own frame."""
        h, f, r = self.length / 2, self.thickness_front / 2, self.thickness_rear / 2
        return [{"polygon": {"points_m": [[-f, -h], [f, -h], [r, h], [-r, h]]}}]


@dataclass(frozen=True)
class Ladder:
    spars: tuple[Spar, ...]
    ribs: tuple[Rib, ...]

    def part(self, name: str) -> Spar | Rib:
        for p in (*self.spars, *self.ribs):
            if p.name == name:
                return p
        raise KeyError(f"no part {name!r} in the wing ladder")


@dataclass(frozen=True)
class Region:
    name: str
    kind: str
    polygon: Polygon


@dataclass(frozen=True)
class ParkingLot:
    name: str
    first: tuple[float, float]
    direction: tuple[float, float]
    count: int
    theta: float

    def space(self, i: int) -> Pose:
        if not 0 <= i < self.count:
            raise IndexError(f"parking lot {self.name} has {self.count} spaces, not {i + 1}")
        return Pose(
            self.first[0] + i * self.direction[0], self.first[1] + i * self.direction[1], self.theta
        )


def region_at(regions: dict[str, Region], x: float, y: float) -> str | None:
    """The name of the region of ``regions`` that covers the point (None: none does)."""
    from shapely.geometry import Point

    pt = Point(x, y)
    return next((r.name for r in regions.values() if r.polygon.covers(pt)), None)


@dataclass(frozen=True)
class Factory:
    regions: dict[str, Region]
    connections: tuple[tuple[str, str], ...]
    parking: dict[str, ParkingLot]
    depot: str
    slots: dict[str, Pose]  # part -> pose in the depot
    station: str
    cad_origin: Pose  # the ladder's CAD origin, in the station
    # Given in the file (the rest derived, syndicate.layout):
    routes: dict[str, tuple[tuple[float, float], float]]  # spar -> (pivot, transit row y)
    lanes: dict[str, float]  # the lines robots drive along (LANES), m
    # Pillars, racks, walls: floor no robot or carried part may cross, by name.
    obstacles: dict[str, Polygon] = field(default_factory=dict)
    # Where the run's frame lies in factory.json's: turned a quarter where the file's
    # ladder runs along y (syndicate.frame); the identity otherwise.
    frame: Pose = IDENTITY

    def region_of(self, x: float, y: float) -> str | None:
        """The region a point is in (None: nowhere named)."""
        return region_at(self.regions, x, y)

    def assembled(self, part: Spar | Rib) -> Pose:
        """Where a part goes: its CAD pose placed at the station."""
        return self.cad_origin.compose(part.pose)


def load_ladder(path: str | Path | None = None) -> Ladder:
    path = Path(path) if path else _data("wing_ladder.json")
    doc, r = load_json(path), Reader(str(path))
    r.keys(doc, "document", ("description", "units", "spars", "ribs"))
    spars = []
    for i, s in enumerate(r.items(doc, "spars", "document")):
        w = f"spars[{i}]"
        r.keys(s, w, ("name", "kind", "length_m", "width_m", "pose_cad", "posts_cad"))
        posts = []
        for j, p in enumerate(r.items(s, "posts_cad", w)):
            pw = f"{w}.posts_cad[{j}]"
            r.keys(p, pw, ("name", "x_m", "y_m", "radius_m"))
            posts.append(
                Post(
                    r.text(p, "name", pw),
                    r.bounded(p, "x_m", pw, MAX_PART_M),
                    r.bounded(p, "y_m", pw, MAX_PART_M),
                    r.bounded(p, "radius_m", pw, 1.0, positive=True),
                )
            )
        spars.append(
            Spar(
                r.text(s, "name", w),
                r.bounded(s, "length_m", w, MAX_PART_M, positive=True),
                r.bounded(s, "width_m", w, 1.0, positive=True),
                r.pose(r.mapping(s, "pose_cad", w), f"{w}.pose_cad", MAX_PART_M),
                tuple(posts),
            )
        )
    ribs = []
    for i, b in enumerate(r.items(doc, "ribs", "document")):
        w = f"ribs[{i}]"
        r.keys(
            b,
            w,
            (
                "name",
                "kind",
                "station",
                "flipped",
                "length_m",
                "thickness_front_m",
                "thickness_rear_m",
                "pose_cad",
                "holes_cad",
            ),
        )
        holes = []
        for j, h in enumerate(r.items(b, "holes_cad", w)):
            hw = f"{w}.holes_cad[{j}]"
            r.keys(h, hw, ("x_m", "y_m"))
            holes.append((r.bounded(h, "x_m", hw, MAX_PART_M), r.bounded(h, "y_m", hw, MAX_PART_M)))
        if len(holes) != 2:
            raise r.fail(f"{w}.holes_cad", "two fastener holes (one at each end)", len(holes))
        ribs.append(
            Rib(
                r.text(b, "name", w),
                r.integer(b, "station", w, minimum=1, maximum=1000),
                r.flag(b, "flipped", w, False),
                r.bounded(b, "length_m", w, MAX_PART_M, positive=True),
                r.bounded(b, "thickness_front_m", w, 1.0, positive=True),
                r.bounded(b, "thickness_rear_m", w, 1.0, positive=True),
                r.pose(r.mapping(b, "pose_cad", w), f"{w}.pose_cad", MAX_PART_M),
                tuple(holes),
            )
        )
    if len(spars) != 2 or len(ribs) < 2:
        raise DataError(
            f"{path}: a wing ladder has 2 spars and at least 2 ribs, "
            f"got {len(spars)} and {len(ribs)}"
        )
    names = [p.name for p in (*spars, *ribs)]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise DataError(f"{path}: part name {dup!r} is used twice; each part needs its own")
    stations = sorted(b.station for b in ribs)
    if stations != list(range(1, len(ribs) + 1)):
        raise DataError(
            f"{path}: ribs[].station: expected each of 1..{len(ribs)} once, got {stations}"
        )
    return Ladder(tuple(spars), tuple(ribs))


def load_factory(path: str | Path | None = None, parts: list[str] | None = None) -> Factory:
    """The factory floor of ``factory.json`` (the package's by default), validated: each
    error names the file and the field. ``parts``: the ladder's, each of which needs a
    depot slot (and only whose routes may be given)."""
    path = Path(path) if path else _data("factory.json")
    doc, r = load_json(path), Reader(str(path))
    r.keys(
        doc,
        "document",
        (
            "description",
            "units",
            "regions",
            "connections",
            "parking_lots",
            "depot",
            "station",
            "routes",
            "lanes",
            "obstacles",
        ),
    )
    regions = _regions(r, doc, path)
    connections = []
    for j, c in enumerate(r.items(doc, "connections", "document")):
        if not (isinstance(c, list) and len(c) == 2 and all(x in regions for x in c)):
            raise r.fail(f"connections[{j}]", "a pair of region names", c)
        connections.append((c[0], c[1]))
    lots = _parking_lots(r, doc, regions)
    depot = r.mapping(doc, "depot", "document")
    r.keys(depot, "depot", ("region", "comment", "slots"))
    slots = {
        k: r.pose(v, f"depot.slots.{k}", MAX_FLOOR_M)
        for k, v in r.mapping(depot, "slots", "depot").items()
    }
    for part in parts or ():
        if part not in slots:
            raise DataError(f"{path}: depot.slots.{part}: missing (every part needs a slot)")
    station = r.mapping(doc, "station", "document")
    r.keys(station, "station", ("region", "cad_origin"))
    # Routes and lanes are the designer's choice where given; the rest is derived from the
    # geometry (syndicate.layout).
    routes = _routes(r, doc, parts)
    obstacles = _obstacles(r, doc, regions, path)
    lanes = _lanes(r, doc)
    cad_origin = r.pose(
        r.mapping(station, "cad_origin", "station"), "station.cad_origin", MAX_FLOOR_M
    )
    factory = Factory(
        regions,
        tuple(connections),
        lots,
        r.text(depot, "region", "depot"),
        slots,
        r.text(station, "region", "station"),
        cad_origin,
        routes,
        lanes,
        obstacles,
    )
    # A ladder along y: the floor is laid out turned a quarter (syndicate.frame).
    from syndicate.frame import quarter_turns, turned

    k = quarter_turns(cad_origin.theta)
    if k and (routes or lanes):
        raise r.fail(
            "lanes" if lanes else "routes",
            "none, in a factory whose ladder runs along y (its lanes and routes are derived "
            "in the frame turned to lay it along x)",
            sorted(lanes or routes),
        )
    return turned(factory, -k)


def _regions(r: Reader, doc: Any, path: Path) -> dict[str, Region]:
    """``regions``: each of a known kind, a simple polygon, no two intersecting."""
    regions = {}
    for name, g in r.mapping(doc, "regions", "document").items():
        w = f"regions.{name}"
        r.keys(g, w, ("kind", "polygon_m"))
        kind = r.text(g, "kind", w)
        if kind not in REGION_KINDS:
            raise r.fail(f"{w}.kind", f"one of {', '.join(REGION_KINDS)}", kind)
        regions[name] = Region(name, kind, _polygon(r, g, w))
    names = sorted(regions)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            overlap = regions[a].polygon.intersection(regions[b].polygon).area
            if overlap > 1e-9:
                raise DataError(
                    f"{path}: regions.{a} and regions.{b} intersect "
                    f"({overlap:.3f} m^2); no two regions may"
                )
    return regions


def _parking_lots(r: Reader, doc: Any, regions: dict[str, Region]) -> dict[str, ParkingLot]:
    """``parking_lots``: each a parking region's, its spaces from the first along a
    direction."""
    lots = {}
    for name, lot in r.mapping(doc, "parking_lots", "document").items():
        w = f"parking_lots.{name}"
        if name not in regions or regions[name].kind != "parking":
            raise r.fail(w, "the name of a parking region", name)
        r.keys(lot, w, ("first_m", "direction_m", "count", "theta_deg"))
        lots[name] = ParkingLot(
            name,
            r.pair(lot, "first_m", w),
            r.pair(lot, "direction_m", w),
            r.integer(lot, "count", w, minimum=1, maximum=10_000),
            math.radians(r.number(lot, "theta_deg", w, default=0.0)),
        )
    return lots


def _routes(r: Reader, doc: Any, parts: list[str] | None) -> dict:
    """``routes`` (optional): a spar's carry by its pivot and transit row, each a spar's."""
    routes = {}
    for name, route in r.mapping(doc, "routes", "document", {}).items():
        if name == "comment":
            continue
        r.keys(route, f"routes.{name}", ("pivot_m", "transit_y_m"))
        if parts is not None and name not in parts:
            raise r.fail(f"routes.{name}", f"a spar of the ladder ({', '.join(parts)})", name)
        routes[name] = (
            r.pair(route, "pivot_m", f"routes.{name}"),
            r.number(route, "transit_y_m", f"routes.{name}"),
        )
    return routes


def _lanes(r: Reader, doc: Any) -> dict[str, float]:
    """``lanes`` (optional): the designer's lanes, each a known one's."""
    lanes_doc = r.mapping(doc, "lanes", "document", {})
    known = {f"{k}_m" for k in (*LANES, "staging_y")} | {"comment"}
    for key in lanes_doc if isinstance(lanes_doc, dict) else ():
        if key not in known:
            raise r.fail(f"lanes.{key}", f"one of {', '.join(sorted(known - {'comment'}))}", key)
    return {
        k: r.number(lanes_doc, f"{k}_m", "lanes")
        for k in (*LANES, "staging_y")
        if f"{k}_m" in lanes_doc
    }


def _polygon(r: Reader, g: Any, w: str) -> Polygon:
    """``g``'s ``polygon_m``: a simple polygon of 3 or more points on the floor's scale."""
    pts = [
        r.pair({"p": p}, "p", f"{w}.polygon_m[{j}]")
        for j, p in enumerate(r.items(g, "polygon_m", w))
    ]
    for j, (x, y) in enumerate(pts):
        if max(abs(x), abs(y)) > MAX_FLOOR_M:
            raise r.fail(f"{w}.polygon_m[{j}]", f"coordinates within +-{MAX_FLOOR_M:g} m", [x, y])
    poly = Polygon(pts) if len(pts) >= 3 else None
    if poly is None or not poly.is_valid or poly.area <= 0:
        raise r.fail(f"{w}.polygon_m", "a simple polygon of 3 or more points", pts)
    return poly


def _obstacles(r: Reader, doc: dict, regions: dict[str, Region], path: Path) -> dict[str, Polygon]:
    """The optional ``obstacles``: a list of ``{name, polygon_m}`` (pillars, racks, walls),
    each on the floor (it meets a region) and apart from the others; unnamed ones are
    ``obstacle-1``, ``obstacle-2``..."""
    out: dict[str, Polygon] = {}
    for i, o in enumerate(r.items(doc, "obstacles", "document", default=[])):
        w = f"obstacles[{i}]"
        r.keys(o, w, ("name", "polygon_m", "comment"))
        name = r.text(o, "name", w, default=f"obstacle-{i + 1}")
        if name in out or name in regions:
            raise r.fail(f"{w}.name", "a name no region or other obstacle has", name)
        poly = _polygon(r, o, w)
        if not any(g.polygon.intersects(poly) for g in regions.values()):
            raise r.fail(f"{w}.polygon_m", "a polygon that meets a region of the floor", name)
        for other, q in out.items():
            if q.intersection(poly).area > 1e-9:
                raise DataError(f"{path}: {w} ({name}) overlaps {other}; merge them into one")
        out[name] = poly
    return out


@dataclass(frozen=True)
class Member:
    name: str
    kind: str
    home: Pose  # its parking space


def load_roster(factory: Factory, path: str | Path | None = None) -> list[Member]:
    path = Path(path) if path else _data("roster.json")
    doc, r = load_json(path), Reader(str(path))
    r.keys(doc, "document", ("description", "robots", "parking_lot"))
    kinds = load_kinds()
    lot_name = r.text(doc, "parking_lot", "document")
    if lot_name not in factory.parking:
        raise r.fail("parking_lot", f"one of {', '.join(sorted(factory.parking))}", lot_name)
    lot = factory.parking[lot_name]
    members, space = [], 0
    for i, entry in enumerate(r.items(doc, "robots", "document")):
        w = f"robots[{i}]"
        r.keys(entry, w, ("kind", "count"))
        kind = r.text(entry, "kind", w)
        if kind not in kinds:  # here, not 8 s into the launch in a child's traceback
            raise r.fail(f"{w}.kind", f"one of {', '.join(sorted(kinds))}", kind)
        for n in range(r.integer(entry, "count", w, minimum=1, maximum=1000)):
            if space >= lot.count:
                raise DataError(f"{path}: {w}: more robots than {lot.name}'s {lot.count} spaces")
            members.append(Member(f"{kind}-{n + 1}", kind, lot.space(space)))
            space += 1
    return members


@dataclass(frozen=True)
class World:
    ladder: Ladder
    factory: Factory
    roster: list[Member]

    def scenario(
        self,
        step: float = 0.02,
        pose_rate: float = 50.0,
        seed: int | None = None,
        depot_noise_m: float = 0.003,
        depot_noise_deg: float = 0.2,
    ) -> dict[str, Any]:
        """The simulator's scenario: robots in their parking spaces, parts in the depot.

        With a ``seed``, each part lies off its nominal slot by up to
        ``depot_noise_m`` in x and y and ``depot_noise_deg`` in heading (uniform,
        from a generator seeded with ``seed``), as parts loaded by hand would:
        the leader senses where they are. The same seed gives the same world.
        """
        if seed is not None and (not isinstance(seed, int) or seed < 0):
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        rng = random.Random(seed) if seed is not None else None

        def pose(p: Pose) -> dict[str, float]:
            return {"x_m": p.x, "y_m": p.y, "theta_deg": math.degrees(p.theta)}

        def slot(name: str) -> Pose:
            p = self.factory.slots[name]
            if rng is None:
                return p
            n, a = depot_noise_m, math.radians(depot_noise_deg)
            return Pose(
                p.x + rng.uniform(-n, n), p.y + rng.uniform(-n, n), p.theta + rng.uniform(-a, a)
            )

        parts = [
            {
                "name": p.name,
                "kind": "spar" if isinstance(p, Spar) else "rib",
                "shapes": p.shapes(),
                "pose": pose(slot(p.name)),
                "placed": isinstance(p, Rib),  # ribs wait on racks, at height
            }
            for p in (*self.ladder.spars, *self.ladder.ribs)
        ]
        robots = [{"name": m.name, "kind": m.kind, "pose": pose(m.home)} for m in self.roster]
        obstacles = [
            {"name": n, "polygon_m": [list(p) for p in g.exterior.coords[:-1]]}
            for n, g in self.factory.obstacles.items()
        ]
        return {
            "robots": robots,
            "parts": parts,
            "obstacles": obstacles,
            "settings": {"step_s": step, "pose_rate_hz": pose_rate},
        }


WORLD_FILES = {"ladder": "wing_ladder.json", "factory": "factory.json", "roster": "roster.json"}


def load_world(
    ladder: str | Path | None = None,
    factory: str | Path | None = None,
    roster: str | Path | None = None,
    *,
    directory: str | Path | None = None,
) -> World:
    """The ladder, the factory and the roster (the package's data files by default).

    ``directory``: a world of the user's own, a folder holding any of
    ``wing_ladder.json``, ``factory.json`` and ``roster.json`` (a file it lacks
    is the package's own). A file given by name takes precedence over the
    folder's. Any other ``.json`` file there is an error (a misspelt name would
    otherwise be ignored silently).

    Raises:
        simulator.DataError: a file is missing, unreadable or invalid (naming the file
            and the field).
    """
    given = {"ladder": ladder, "factory": factory, "roster": roster}
    if directory is not None:
        folder = Path(directory)
        if not folder.is_dir():
            raise DataError(f"{folder}: not a directory (a world is a folder of JSON files)")
        known = set(WORLD_FILES.values())
        stray = sorted(p.name for p in folder.glob("*.json") if p.name not in known)
        if stray:
            raise DataError(
                f"{folder}: {', '.join(stray)}: not a world file "
                f"(expected any of {', '.join(sorted(known))})"
            )
        for key, name in WORLD_FILES.items():
            if given[key] is None and (folder / name).is_file():
                given[key] = folder / name
    lad = load_ladder(given["ladder"])
    fac = load_factory(given["factory"], [p.name for p in (*lad.spars, *lad.ribs)])
    return World(lad, fac, load_roster(fac, given["roster"]))
