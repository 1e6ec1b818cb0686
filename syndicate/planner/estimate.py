"""Step durations from each world's own floor.

``data/durations.json`` holds what each step took on the default world. On another floor a
step drives further or less far: a station 15 m further away makes every carry and every
rib's trip longer, and a ladder whose holds clear the rib-catcher makes no carrier shuffle.
This module times the motions of each step on both floors the same way, from the layout
and the robot kinds' limits (trapezoidal profiles, a ``move_to`` per pose: straight, then
a turn in place), and moves the measured duration by the difference. What the motion time
leaves out (grabbing, settling, waiting for the floor) is in the measured part, and
cancels.

Motions timed, per step kind (other kinds keep their measured durations):

- ``carry_spar``: the group's motions of the layout's carry (:attr:`Layout.carries`), a
  rotation at the rate its farthest carrier allows;
- ``bring_rib``: from under the rack along the rib road to the mouth
  (:func:`syndicate.routes.road_route`);
- ``fetch_rib``: to under the rack (:func:`syndicate.routes.rack_route`), the first rib's
  from the rib-carrier's parking space, each next one's from the mouth;
- ``stage_catcher``: the catcher from its parking space up to its row
  (:func:`syndicate.routes.to_row`);
- ``shuffle``: the carrier shuffles the run will make at each rib (the check's,
  :func:`syndicate.precheck.shuffles`): none, no time; each one, the measured shuffle
  moved by the spare carrier's drive there and the one let go's drive home.

The planner knows durations, not geometry (architecture.md, Toward planning): this is
where the floor becomes durations, once per floor plan, before the plan is made.
"""

from __future__ import annotations

import math
from statistics import mean
from typing import Any

from behaviors.plans import Profile, rotation_limits
from simulator.geometry import Pose, wrap
from simulator.model import RobotKind
from syndicate.insertion import catcher_start, rib_plan
from syndicate.layout import Layout, layout, spar_team
from syndicate.routes import parking_route, rack_route, road_route, spare_route, to_row
from syndicate.world import Spar

TIMED = ("carry_spar", "bring_rib", "fetch_rib", "stage_catcher", "shuffle")


def route_seconds(kind: RobotKind, start: Pose, route: list[Pose]) -> float:
    """The time of driving ``route`` from ``start`` at ``kind``'s limits: each pose a
    ``move_to`` (straight with the heading held, then a turn in place), each from rest."""
    t, at = 0.0, start
    for p in route:
        d = math.hypot(p.x - at.x, p.y - at.y)
        if d > 1e-9:
            t += Profile(d, kind.max_speed, kind.max_accel).duration
        turn = wrap(p.theta - at.theta)
        if abs(turn) > 1e-9:
            t += Profile(turn, kind.max_turn_rate, kind.max_turn_accel).duration
        at = p
    return t


def carry_seconds(lay: Layout, spar: Spar, at: Pose, kind: RobotKind) -> float:
    """The time of the group motions of ``spar``'s carry from ``at``: translations at the
    carriers' limits, rotations about a point at the rate its farthest carrier allows."""
    t = 0.0
    for step in lay.carries[spar.name]:
        motion, after = step.motion(at)
        if len(motion) == 3:
            px, py, angle = motion
            k = kind
            limits = (k.max_speed, k.max_accel, k.max_turn_rate, k.max_turn_accel)
            members = [(math.hypot(c.x - px, c.y - py), *limits) for c in spar_team(spar, at, k)]
            w, a = rotation_limits(members)
            if abs(angle) > 1e-9:
                t += Profile(angle, w, a).duration
        else:
            d = math.hypot(*motion)
            if d > 1e-9:
                t += Profile(d, kind.max_speed, kind.max_accel).duration
        at = after
    return t


def motion_seconds(world: Any, kinds: dict[str, RobotKind]) -> dict[tuple[str, str], float]:
    """(step kind, part) -> the seconds of motion of that step on ``world``'s floor (the
    kinds of :data:`TIMED`; for ``shuffle``, the seconds of each shuffle at that rib, 0
    where the run makes none). Parts are named without a cell's prefix."""
    from syndicate.precheck import shuffles

    lay = layout(world, kinds)
    f, lad, lanes = world.factory, world.ladder, lay.lanes
    sc, rc, cc = kinds["spar-carrier"], kinds["rib-carrier"], kinds["rib-catcher"]
    local = lambda name: name.split(".", 1)[-1]  # noqa: E731
    out: dict[tuple[str, str], float] = {}
    for spar in lad.spars:
        out["carry_spar", local(spar.name)] = carry_seconds(lay, spar, f.slots[spar.name], sc)
    homes = {m.kind: m.home for m in reversed(world.roster)}  # each kind's first robot
    spare = [m.home for m in world.roster if m.kind == "spar-carrier"][-1]
    ribs = sorted(lad.ribs, key=lambda r: r.station)
    here = homes["rib-carrier"]
    for k, rib in enumerate(ribs):
        plan = rib_plan(rib, lad, f, cc, lanes)
        slot = f.slots[rib.name]
        out["fetch_rib", local(rib.name)] = route_seconds(
            rc, here, rack_route(f, lanes, here, slot, None)
        )
        at_rack = Pose(slot.x, slot.y, slot.theta)
        road = road_route(lay, at_rack, plan.travel_heading, plan.mouth[0], 0.0)
        out["bring_rib", local(rib.name)] = route_seconds(rc, at_rack, road)
        here = road[-1]
        if k == 0:
            start = catcher_start(plan)
            row = lanes["catcher_row_y"]
            home = homes["rib-catcher"]
            route = [*to_row(lanes, home, row, start.theta), Pose(start.x, row, start.theta)]
            out["stage_catcher", local(rib.name)] = route_seconds(cc, home, route)
    made = shuffles(world, kinds, lay)
    if made is None:  # no hold clear of the catcher: the measured ones (the check refuses it)
        return out
    for rib in ribs:
        t = 0.0
        for hold in made.get(rib.name, []):  # the spare drives in there, the one let go home
            t += route_seconds(sc, spare, spare_route(lanes, spare, hold))
            t += route_seconds(sc, hold, parking_route(lanes, hold, spare))
        out["shuffle", local(rib.name)] = t
    return out


_MOTIONS: dict[tuple, dict[tuple[str, str], float]] = {}


def floor_motions(world: Any, key: tuple) -> dict[tuple[str, str], float]:
    """:func:`motion_seconds` of ``world``, made once per floor plan (``key``: the
    plan's, equal for a site's shifted copies of one world); empty where its layout
    cannot be made (its check says why)."""
    if key not in _MOTIONS:
        from simulator.model import load_kinds
        from syndicate.layout import LayoutError

        try:
            _MOTIONS[key] = motion_seconds(world, load_kinds())
        except (LayoutError, ValueError, KeyError):
            # A floor with no layout, or a roster without a step's kind (a user's own
            # tree): its steps keep the measured durations; its check says what is wrong.
            _MOTIONS[key] = {}
    return _MOTIONS[key]


def estimated(
    durations: dict[str, Any],
    kind: str,
    part: str,
    motions: dict[tuple[str, str], float],
    reference: dict[tuple[str, str], float],
    same_ladder: bool,
) -> float:
    """A step's duration on a floor whose motions are ``motions``: its measured duration
    on the default world (whose motions are ``reference``; ``durations``:
    :func:`syndicate.planner.model.load_durations`), moved by how much longer or shorter
    its motions are here. ``same_ladder``: the default world's ladder, whose parts were
    measured one by one; else the kind's ``default_s``, against the mean of the kind's
    reference motions. A shuffle the run does not make takes no time; one it makes is
    timed from the shuffles that were made (the measured ones that are not 0)."""
    default, measured = durations[kind]
    name = part.split(".", 1)[-1]
    base = measured.get(name, default) if same_ladder else default
    if kind not in TIMED or (kind, name) not in motions:
        return base
    here = motions[kind, name]
    if kind == "shuffle":
        if here <= 0:
            return 0.0
        made = {n: v for n, v in measured.items() if v > 0}
        if not made:
            return base
        if same_ladder and name in made:
            base, ref = made[name], reference.get((kind, name), 0.0)
        else:
            base = mean(made.values())
            ref = mean(reference.get((kind, n), 0.0) for n in made)
        return max(0.0, base + here - ref)
    if same_ladder and (kind, name) in reference:
        ref = reference[kind, name]
    else:
        ref = mean(v for (k, _), v in reference.items() if k == kind)
    return max(0.0, base + here - ref)
