"""The planning problem: the ladders' steps, the roles that serve them, and the fleet.

The planner knows task structure, durations and connectivity, not geometry
(architecture.md, Toward planning). Each ladder's steps and their
precedences are the assembly's (:func:`syndicate.assembly.assemble_wing_ladder`);
each step is served by a *role* of its ladder, and a role is a number of robots
of one kind held for a span of time:

- ``rear`` / ``front``: a spar's carriers, from its retrieval to the end of the
  ladder (there are no fixtures: they hold it to the end);
- ``carrier:<rib>``: a rib-carrier, from the rib's retrieval (picked from its rack, then
  brought to the station's mouth) to its insertion: one per rib, so two rib-carriers can
  serve one station (one picks the next rib while the other inserts) and one rib-carrier
  serves every rib in turn;
- ``catcher``: the rib-catcher, from its staging to the last detachment;
- ``spare``: one free spar-carrier, from the first carrier shuffle to the last.

Allocation gives each role its robots; the schedule gives each step its start.
Durations come from ``data/durations.json`` (measured on the default world), each moved by
how much longer or shorter its motions are on the cell's own floor
(:mod:`syndicate.planner.estimate`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from typing import Any

from simulator.model import Reader, load_json
from syndicate.fleet import holds, natural
from syndicate.layout import carry_order
from syndicate.planner.estimate import estimated, floor_motions
from syndicate.planner.stepkinds import STEP_KINDS

ROLE_KIND = {
    "rear": "spar-carrier",
    "front": "spar-carrier",
    "spare": "spar-carrier",
    "carrier": "rib-carrier",
    "catcher": "rib-catcher",
}


@dataclass(frozen=True)
class Step:
    id: str  # "Station1:insert:rib-3"
    ladder: str  # its station
    kind: str  # one of syndicate.planner.stepkinds.STEP_KINDS
    part: str  # the part's name on the site
    roles: tuple[str, ...]  # role ids ("Station1:rear") whose robots do it
    duration: float  # s
    preds: tuple[str, ...]  # step ids that must end before it starts


@dataclass(frozen=True)
class Role:
    id: str  # "Station1:rear"
    ladder: str
    name: str  # rear | front | spare | carrier | catcher
    kind: str  # robot kind
    count: int
    first: str  # the step that starts its span
    last: str | None  # the step that ends it (None: the ladder's end)


@dataclass(frozen=True)
class Robot:
    name: str
    kind: str
    station: str | None  # the station of the cell it is in (None: between cells)
    available: float = 0.0  # s: when it can start a new role


@dataclass
class Problem:
    steps: dict[str, Step]
    roles: dict[str, Role]
    robots: dict[str, Robot]
    travel: dict[tuple[str | None, str], float]  # (from station, to station) -> s
    ladders: list[str]
    fixed: dict[str, list[str]] = field(default_factory=dict)  # role -> its robots, kept
    done: set[str] = field(default_factory=set)  # steps over (re-planning)
    started: dict[str, float] = field(default_factory=dict)  # running steps -> start (s)
    now: float = 0.0
    # (from station, to station) -> the regions crossed on the way, each with when the
    # robot is in it (s from its departure): the lots at either end aside.
    paths: dict[tuple[str, str], tuple[tuple[str, float, float], ...]] = field(default_factory=dict)

    def travel_s(self, robot: str, ladder: str) -> float:
        return self.travel.get((self.robots[robot].station, ladder), 0.0)

    def candidates(self, role: str) -> list[str]:
        r = self.roles[role]
        return sorted((n for n, b in self.robots.items() if b.kind == r.kind), key=natural)


def load_durations(path: Any = None) -> dict[str, Any]:
    """The step durations (``data/durations.json``), validated."""
    path = path or resources.files("syndicate") / "data" / "durations.json"
    doc, r = load_json(path), Reader(str(path))
    r.keys(doc, "document", ("description", "units", "steps", "travel_speed_m_s"))
    steps = r.mapping(doc, "steps", "document")
    for name in steps:  # a duration for no kind of step would be dropped without a word
        if name not in STEP_KINDS:
            raise r.fail(f"steps.{name}", f"a kind of step ({', '.join(STEP_KINDS)})", name)
    out: dict[str, Any] = {}
    for kind, entry_kind in STEP_KINDS.items():
        if kind not in steps:
            if entry_kind.default_s is None:
                raise r.fail(f"steps.{kind}", "a duration for every step kind", None)
            out[kind] = (entry_kind.default_s, {})
            continue
        entry = steps[kind]
        r.keys(entry, f"steps.{kind}", ("default_s", "measured_s"))
        out[kind] = (
            _seconds(r, entry, "default_s", f"steps.{kind}"),
            {
                k: _seconds(r, {k: v}, k, f"steps.{kind}.measured_s")
                for k, v in r.mapping(entry, "measured_s", f"steps.{kind}", {}).items()
            },
        )
    out["speed"] = r.number(doc, "travel_speed_m_s", "document", positive=True)
    return out


def _seconds(r: Reader, obj: Any, key: str, where: str) -> float:
    v = r.bounded(obj, key, where, 1e5)
    if v < 0:
        raise r.fail(f"{where}.{key}", "a duration >= 0 s", v)
    return v


def _layout_key(world: Any) -> tuple:
    """A world's ladder (its CAD poses) and depot (relative to its station), names
    without a cell's prefix: equal for the default world and its copies on a site."""
    o = world.factory.cad_origin

    def rel(p: Any) -> tuple:
        return (round(p.x - o.x, 6), round(p.y - o.y, 6), round(p.theta, 6))

    parts = sorted(
        (q.name.split(".", 1)[-1], type(q).__name__, q.pose, rel(world.factory.slots[q.name]))
        for q in (*world.ladder.spars, *world.ladder.ribs)
    )
    return tuple(parts)


def measured_applies(world: Any) -> bool:
    """Whether the durations measured on the default world serve this cell (the same
    ladder in the same depot); any other takes each step kind's default."""
    from syndicate.world import load_world

    global _DEFAULT_KEY
    if _DEFAULT_KEY is None:
        _DEFAULT_KEY = _layout_key(load_world())
    return _layout_key(world) == _DEFAULT_KEY


def default_motions() -> dict[tuple[str, str], float]:
    """The default world's motions (:func:`syndicate.planner.estimate.motion_seconds`), the
    ones its durations were measured with; made once (each cell of a site asked for it,
    loading the default world and keying its floor anew: 5 ms a cell)."""
    global _REFERENCE
    if _REFERENCE is None:
        from syndicate.world import load_world

        world = load_world()
        _REFERENCE = floor_motions(world, floor_key(world))
    return _REFERENCE


_REFERENCE: dict[tuple[str, str], float] | None = None


_DEFAULT_KEY: tuple | None = None
_SHARED: dict[tuple, bool] = {}  # a floor plan -> whether its carries cross its rib road


def floor_key(world: Any) -> tuple:
    """A cell's floor plan and ladder, relative to its station: equal for a site's shifted
    copies of one world (what is derived from it is made once)."""
    f, o = world.factory, world.factory.cad_origin

    def rel(g: Any) -> tuple:
        return tuple((round(x - o.x, 4), round(y - o.y, 4)) for x, y in g.exterior.coords)

    roster = tuple(
        (m.kind, round(m.home.x - o.x, 4), round(m.home.y - o.y, 4)) for m in world.roster
    )
    return (
        _layout_key(world),
        tuple(sorted((r.kind, rel(r.polygon)) for r in f.regions.values())),
        tuple(sorted(rel(g) for g in f.obstacles.values())),
        repr(sorted(f.lanes.items())),
        repr(sorted(f.routes.items())),
        roster,
    )


def road_shared(world: Any) -> bool:
    """Whether the cell's carries cross its rib road (:attr:`syndicate.layout.Layout.
    road_shared`): its layout's, made once per floor plan (a site's shifted copies of a
    world that derives its lanes share it; lanes and routes set by hand take no search)."""
    key = floor_key(world)
    if key not in _SHARED:
        from simulator.model import load_kinds
        from syndicate.layout import LayoutError, layout

        try:
            _SHARED[key] = layout(world, load_kinds()).road_shared
        except LayoutError:  # the world's check says why; the plan does not
            _SHARED[key] = False
    return _SHARED[key]


def ladder_steps(
    station: str, world: Any, durations: dict[str, Any], floor: bool = True
) -> tuple[list[Step], list[Role]]:
    """One ladder's steps and roles, as the assembly runs them. Their durations are the
    measured ones moved by the cell's own floor (:mod:`syndicate.planner.estimate`), or,
    with ``floor`` false, the measured ones as they are (the default world's)."""
    rear, front = carry_order(world.ladder)
    here = measured_applies(world)
    motions = floor_motions(world, floor_key(world)) if floor else {}
    reference = default_motions() if floor else {}
    ribs = [r.name for r in sorted(world.ladder.ribs, key=lambda r: r.station)]
    sid = lambda kind, part: f"{station}:{kind}:{part}"  # noqa: E731
    rid = lambda name: f"{station}:{name}"  # noqa: E731
    steps: list[Step] = []
    shared = road_shared(world)

    def add(kind: str, part: str, roles: tuple[str, ...], preds: list[str]) -> str:
        s = Step(
            sid(kind, part),
            station,
            kind,
            part,
            tuple(rid(r) for r in roles),
            estimated(durations, kind, part, motions, reference, here),
            tuple(preds),
        )
        steps.append(s)
        return s.id

    f_rear = add("fetch_spar", rear, ("rear",), [])
    c_rear = add("carry_spar", rear, ("rear",), [f_rear])
    f_front = add("fetch_spar", front, ("front",), [f_rear])
    c_front = add("carry_spar", front, ("front",), [c_rear, f_front])
    staged = add("stage_catcher", ribs[0], ("catcher",), [])
    inserted = detached = None
    shuffles = []
    carriers = []
    for rib in ribs:
        carrier = f"carrier:{rib}"
        # Where a carry crosses the rib road, the first rib is fetched after the carries,
        # as the cell's own tree does (syndicate.layout.Layout.road_shared).
        fetch = add(
            "fetch_rib", rib, (carrier,), [c_rear, c_front] if shared and not carriers else []
        )
        bring = add("bring_rib", rib, (carrier,), [fetch])
        after = [c_rear, c_front, staged] if detached is None else [detached]
        shuffle = add("shuffle", rib, ("spare",), after)
        shuffles.append(shuffle)
        attach = add("attach", rib, ("catcher",), [shuffle])
        inserted = add("insert", rib, (carrier, "catcher"), [bring, attach, c_front])
        detached = add("detach", rib, ("catcher",), [inserted])
        carriers.append(Role(rid(carrier), station, "carrier", "rib-carrier", 1, fetch, inserted))
    roles = [
        Role(
            rid("rear"),
            station,
            "rear",
            "spar-carrier",
            len(holds(world.ladder.part(rear).length)),
            f_rear,
            None,
        ),
        Role(
            rid("front"),
            station,
            "front",
            "spar-carrier",
            len(holds(world.ladder.part(front).length)),
            f_front,
            None,
        ),
        *carriers,
        Role(rid("catcher"), station, "catcher", "rib-catcher", 1, staged, detached),
    ]
    busy = [s for s in shuffles if next(x for x in steps if x.id == s).duration > 0]
    if busy:
        roles.append(Role(rid("spare"), station, "spare", "spar-carrier", 1, busy[0], busy[-1]))
    else:  # no shuffle expected: the steps need no spare
        steps = [
            s if s.kind != "shuffle" else Step(s.id, s.ladder, s.kind, s.part, (), 0.0, s.preds)
            for s in steps
        ]
    return steps, roles


def make_problem(
    site: Any, fleet: list[dict] | None = None, durations: dict | None = None, floor: bool = True
) -> Problem:
    """The problem of building every ladder of ``site`` with its fleet (the fleet table's
    rows: name, kind, workspace, free; default: the roster where it starts). ``floor``
    false: the measured durations as they are, whatever each cell's floor
    (:func:`ladder_steps`)."""
    durations = durations or load_durations()
    steps: dict[str, Step] = {}
    roles: dict[str, Role] = {}
    for cell in site.cells:
        s, r = ladder_steps(cell.factory.station, cell, durations, floor)
        steps.update((x.id, x) for x in s)
        roles.update((x.id, x) for x in r)
    rows = fleet or [
        {"name": m.name, "kind": m.kind, "workspace": site.region_of(m.home.x, m.home.y)}
        for m in site.roster
    ]
    robots = {}
    for row in rows:
        cell = site.cell_of(row.get("workspace"))
        robots[row["name"]] = Robot(
            row["name"], row["kind"], cell.factory.station if cell else None
        )
    travel, paths = floor_routes(site, durations["speed"])
    return Problem(steps, roles, robots, travel, site.stations, paths=paths)


def floor_routes(site: Any, speed: float) -> tuple[dict, dict]:
    """The shortest way from each station's cell to each other's through the floor's graph
    of regions (networkx), between the cells' parking lots: the seconds it takes, and the
    regions it crosses with when the robot is in each (from half-way along the edge in to
    half-way along the edge out, s from its departure)."""
    import networkx as nx

    g = site.graph(speed)
    lots = {c.factory.station: next(iter(c.factory.parking), c.factory.station) for c in site.cells}
    travel: dict[tuple[str | None, str], float] = {}
    paths: dict[tuple[str, str], tuple[tuple[str, float, float], ...]] = {}
    for a, la in lots.items():
        dist, way = nx.single_source_dijkstra(g, la, weight="seconds")
        for b, lb in lots.items():
            travel[(a, b)] = 0.0 if a == b else float(dist.get(lb, float("inf")))
            if a == b or lb not in way:
                continue
            nodes, crossed, t = way[lb], [], 0.0
            for i in range(1, len(nodes) - 1):
                e_in = g[nodes[i - 1]][nodes[i]]["seconds"]
                e_out = g[nodes[i]][nodes[i + 1]]["seconds"]
                t += e_in
                crossed.append((nodes[i], t - e_in / 2, t + e_out / 2))
            paths[(a, b)] = tuple(crossed)
        travel[(None, a)] = max(travel[(a, b)] for b in lots) if len(lots) > 1 else 0.0
    return travel, paths
