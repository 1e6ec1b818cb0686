"""A site: several work cells (each a depot, a station and a ladder) on one factory floor.

A single world (:func:`syndicate.world.load_world`) is a site of one cell and
runs as it always has. A site of several cells comes from:

- ``--ladders N``: :func:`generate_site`, N copies of a world side by side
  along +x, each cell translated by its pitch (the world's width plus a gap);
- a world folder holding ``site.json`` (:func:`load_site`): the cells it
  lists, each a world folder of its own (or the package's world) at an
  offset (docs/planning.md shows the format).

In a site of several cells every name is made unique across the floor:
regions are numbered across cells by their base name (``Station1``,
``Station2``, ... ``Corridor1`` to ``Corridor6``), robots by kind
(``spar-carrier-1`` to ``spar-carrier-10``), and each ladder's parts carry
their cell's prefix (``L2.rib-3``). Between neighbouring cells lies a link
corridor (``Link1``, ...) along the parking corridor's band, so the floor is
one connected graph of regions (:meth:`Site.graph`) and a robot can go from
one cell to another.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

from shapely import affinity
from shapely.geometry import box

from simulator.geometry import Pose
from simulator.model import DataError, Reader, load_json
from syndicate.world import Factory, Ladder, Member, Region, World, load_world, region_at

SITE_FILE = "site.json"
GAP_M = 2.0  # floor between generated cells (m), where the link corridor runs
MAX_CELLS = 100


@dataclass(frozen=True)
class Site:
    """The cells of a site and the links between them.

    ``cells[i]`` is a complete world of its own (its ladder, its factory's
    regions, its share of the roster), so the single-station machinery (the
    layout, the check, the assembly's steps) works on each cell unchanged.
    """

    cells: tuple[World, ...]
    links: tuple[Region, ...] = ()
    link_connections: tuple[tuple[str, str], ...] = ()

    @property
    def stations(self) -> list[str]:
        return [c.factory.station for c in self.cells]

    @property
    def roster(self) -> list[Member]:
        return [m for c in self.cells for m in c.roster]

    @cached_property
    def regions(self) -> dict[str, Region]:
        out = {n: g for c in self.cells for n, g in c.factory.regions.items()}
        out.update({g.name: g for g in self.links})
        return out

    @cached_property
    def obstacles(self) -> dict[str, Any]:
        """Every cell's obstacles (pillars, racks, walls) by name: shapely polygons."""
        return {n: g for c in self.cells for n, g in c.factory.obstacles.items()}

    def cell(self, station: str) -> World:
        """The cell whose station this is."""
        for c in self.cells:
            if c.factory.station == station:
                return c
        raise KeyError(
            f"no station {station!r} on this site (stations: {', '.join(self.stations)})"
        )

    def cell_of(self, region: str | None) -> World | None:
        """The cell a region belongs to (None: a link between cells, or nowhere)."""
        return next((c for c in self.cells if region in c.factory.regions), None)

    def region_of(self, x: float, y: float) -> str | None:
        """The region a point is in, on the whole site (None: nowhere named)."""
        return region_at(self.regions, x, y)

    def connections(self) -> list[tuple[str, str]]:
        return [e for c in self.cells for e in c.factory.connections] + list(self.link_connections)

    def graph(self, speed_m_s: float = 0.5) -> Any:
        """The floor's regions as a networkx graph: an edge per connection, weighted by the
        seconds it takes to go from one region's centroid to the other's at ``speed_m_s``."""
        import networkx as nx

        g = nx.Graph()
        regions = self.regions
        for name, r in regions.items():
            g.add_node(name, kind=r.kind)
        for a, b in self.connections():
            d = regions[a].polygon.centroid.distance(regions[b].polygon.centroid)
            g.add_edge(a, b, seconds=d / speed_m_s, metres=d)
        return g

    def scenario(self, **kwargs: Any) -> dict[str, Any]:
        """The simulator's scenario of the whole site (see :meth:`World.scenario`); each
        cell's parts lie off their slots by a noise of their own (its seed plus the cell's
        index)."""
        seed = kwargs.pop("seed", None)
        out: dict[str, Any] = {"robots": [], "parts": [], "obstacles": []}
        for i, c in enumerate(self.cells):
            doc = c.scenario(**kwargs, seed=None if seed is None else seed + i)
            for key in ("robots", "parts", "obstacles"):
                out[key] += doc[key]
            out["settings"] = doc["settings"]
        return out


def _renumber(name: str, counters: dict[str, int]) -> str:
    base = re.sub(r"\d+$", "", name) or name
    counters[base] = counters.get(base, 0) + 1
    return f"{base}{counters[base]}"


def _shift_pose(p: Pose, dx: float, dy: float) -> Pose:
    return Pose(p.x + dx, p.y + dy, p.theta)


def _place(
    world: World, dx: float, dy: float, prefix: str, regions: dict[str, int], robots: dict[str, int]
) -> World:
    """One cell: the world translated by (dx, dy), its names made unique across the site."""
    f = world.factory
    rn = {n: _renumber(n, regions) for n in f.regions}
    pn = {p.name: f"{prefix}{p.name}" for p in (*world.ladder.spars, *world.ladder.ribs)}
    ladder = Ladder(
        tuple(replace(s, name=pn[s.name]) for s in world.ladder.spars),
        tuple(replace(r, name=pn[r.name]) for r in world.ladder.ribs),
    )
    lanes = {k: v + (dx if k.endswith("_x") else dy) for k, v in f.lanes.items()}
    factory = Factory(
        {
            rn[n]: Region(rn[n], g.kind, affinity.translate(g.polygon, dx, dy))
            for n, g in f.regions.items()
        },
        tuple((rn[a], rn[b]) for a, b in f.connections),
        {
            rn[n]: replace(lot, name=rn[n], first=(lot.first[0] + dx, lot.first[1] + dy))
            for n, lot in f.parking.items()
        },
        rn[f.depot],
        {pn[k]: _shift_pose(p, dx, dy) for k, p in f.slots.items() if k in pn},
        rn[f.station],
        _shift_pose(f.cad_origin, dx, dy),
        {pn[k]: ((pv[0] + dx, pv[1] + dy), row + dy) for k, (pv, row) in f.routes.items()},
        lanes,
        {f"{prefix}{n}": affinity.translate(g, dx, dy) for n, g in f.obstacles.items()},
    )
    roster = []
    for m in world.roster:
        robots[m.kind] = robots.get(m.kind, 0) + 1
        roster.append(Member(f"{m.kind}-{robots[m.kind]}", m.kind, _shift_pose(m.home, dx, dy)))
    return World(ladder, factory, roster)


def _links(cells: list[World]) -> tuple[tuple[Region, ...], tuple[tuple[str, str], ...]]:
    """A link corridor between each cell and the next along x: across the gap, over the
    band of the cells' corridors that touch the gap (their parking-side corridors)."""
    links, edges = [], []
    for i in range(len(cells) - 1):
        a, b = cells[i].factory, cells[i + 1].factory
        ax = max(g.polygon.bounds[2] for g in a.regions.values())
        bx = min(g.polygon.bounds[0] for g in b.regions.values())
        if bx - ax <= 1e-6:
            continue
        edge_a = [g for g in a.regions.values() if abs(g.polygon.bounds[2] - ax) < 1e-6]
        edge_b = [g for g in b.regions.values() if abs(g.polygon.bounds[0] - bx) < 1e-6]
        pairs = [
            (ga, gb)
            for ga in edge_a
            for gb in edge_b
            if ga.kind in ("corridor", "parking")
            and gb.kind in ("corridor", "parking")
            and min(ga.polygon.bounds[3], gb.polygon.bounds[3])
            > max(ga.polygon.bounds[1], gb.polygon.bounds[1])
        ]
        if not pairs:
            continue
        lo = min(max(ga.polygon.bounds[1], gb.polygon.bounds[1]) for ga, gb in pairs)
        hi = max(min(ga.polygon.bounds[3], gb.polygon.bounds[3]) for ga, gb in pairs)
        name = f"Link{len(links) + 1}"
        links.append(Region(name, "corridor", box(ax, lo, bx, hi)))
        for ga, gb in pairs:
            edges += [(ga.name, name), (name, gb.name)]
    return tuple(links), tuple(dict.fromkeys(edges))


def _width(world: World) -> float:
    xs = [g.polygon.bounds for g in world.factory.regions.values()]
    return max(b[2] for b in xs) - min(b[0] for b in xs)


def place_cells(worlds: list[tuple[World, tuple[float, float]]]) -> Site:
    """A site of these worlds, each translated by its offset (m). One world at (0, 0) is
    the site of that world, names unchanged."""
    if len(worlds) == 1 and worlds[0][1] == (0.0, 0.0):
        return Site((worlds[0][0],))
    regions: dict[str, int] = {}
    robots: dict[str, int] = {}
    cells = [
        _place(w, dx, dy, f"L{i + 1}.", regions, robots) for i, (w, (dx, dy)) in enumerate(worlds)
    ]
    links, edges = _links(cells)
    return Site(tuple(cells), links, edges)


def generate_site(ladders: int, world: World | None = None) -> Site:
    """``ladders`` copies of ``world`` (the package's by default) side by side along +x,
    ``GAP_M`` apart, each with its own ladder, station and robots."""
    if not isinstance(ladders, int) or not 1 <= ladders <= MAX_CELLS:
        raise ValueError(f"ladders: expected an integer 1..{MAX_CELLS}, got {ladders!r}")
    base = world or load_world()
    pitch = cell_pitch(base)
    return place_cells([(base, (i * pitch, 0.0)) for i in range(ladders)])


def cell_pitch(world: World) -> float:
    """How far apart along x copies of ``world`` lie on a site: its floor's width and
    :data:`GAP_M` (m)."""
    return _width(world) + GAP_M


def load_site(directory: str | Path | None = None, ladders: int | None = None) -> Site:
    """The site of a world folder: its ``site.json`` if it has one, else the folder's one
    world (:func:`syndicate.world.load_world`), copied ``ladders`` times if given.

    ``site.json``: ``{"description": ..., "cells": [{"world": "FOLDER" | null,
    "offset_m": [x, y]}, ...]}``; each cell's folder is relative to the site's (null:
    the package's world).

    Raises:
        simulator.DataError: a file is missing or invalid (naming the file and the field).
    """
    folder = Path(directory) if directory else None
    if ladders is not None and not (isinstance(ladders, int) and 0 <= ladders <= MAX_CELLS):
        # --ladders 101: said plainly, not a traceback from the copying below.
        raise DataError(
            f"--ladders: expected 1..{MAX_CELLS} ladders (a site of more is not supported), "
            f"got {ladders!r}"
        )
    if folder is None or not (folder / SITE_FILE).is_file():
        world = load_world(directory=folder)
        return generate_site(ladders, world) if ladders else Site((world,))
    if ladders:
        raise DataError(f"{folder / SITE_FILE}: a site lists its own cells; drop --ladders")
    path = folder / SITE_FILE
    doc, r = load_json(path), Reader(str(path))
    r.keys(doc, "document", ("description", "cells"))
    entries = r.items(doc, "cells", "document")
    if not 1 <= len(entries) <= MAX_CELLS:
        raise r.fail("cells", f"1..{MAX_CELLS} cells", len(entries))
    worlds = []
    for i, entry in enumerate(entries):
        w = f"cells[{i}]"
        r.keys(entry, w, ("world", "offset_m"))
        sub = entry.get("world") if isinstance(entry, dict) else None
        if sub is not None and not isinstance(sub, str):
            raise r.fail(f"{w}.world", "a folder name (or null: the package's world)", sub)
        try:
            world = load_world(directory=folder / sub if sub else None)
        except DataError as exc:
            raise DataError(f"{path}: {w}.world: {exc}") from None
        worlds.append((world, r.pair(entry, "offset_m", w)))
    site = place_cells(worlds)
    regions = list(site.regions.values())
    for i, a in enumerate(regions):
        for b in regions[i + 1 :]:
            if a.polygon.intersection(b.polygon).area > 1e-9:
                raise DataError(f"{path}: cells overlap: {a.name} and {b.name} intersect")
    return site


def site_summary(site: Site) -> str:
    """One line per cell: its station, ladder and robots."""
    lines = []
    for c in site.cells:
        parts = len(c.ladder.spars) + len(c.ladder.ribs)
        kinds: dict[str, int] = {}
        for m in c.roster:
            kinds[m.kind] = kinds.get(m.kind, 0) + 1
        crew = ", ".join(f"{n} {k}" for k, n in kinds.items())
        lines.append(f"{c.factory.station}: {parts} parts, {crew}")
    return "\n".join(lines)
