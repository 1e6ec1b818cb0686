"""The geometry of rib insertion: where the rib-carrier, the rib-catcher and the carriers go.

All of it is computed from the ladder's data (no coordinates are hard-coded):

- A rib is inserted from the side of its posts it ends up on (``side`` +1:
  the +x side, every rib but the flipped one). It travels between the spars
  tilted by :data:`TRAVEL_TILT` (short enough in y to clear the posts), turns
  in place to the entry angle :data:`ENTRY_TILT` at a point clear of every
  post, slides in until its front corner is at its final place (the pivot),
  then rotates about that corner into its pose: its rear end swings in to its
  rear post and taps the rib-catcher's target there. Rotating about the front
  corner only ever moves the rib away from the spars' faces and posts (tested
  in the run: no collisions).
- The rib-catcher attaches its target flush with the rear post, on the rib's
  side, protruding :data:`TARGET_REACH` into the rib's place so that the tap
  is a contact. It arrives turned by :data:`CATCHER_SWING` and rotates about
  the end of its arm into line, perpendicular to the spar.
- A spar-carrier is in the catcher's way when its base meets the floor the
  catcher's base sweeps (:func:`catcher_sweep`); an alternative hold is then
  chosen (:func:`alternative_hold`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import shapely
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.ops import unary_union

from simulator.geometry import Pose, wrap
from simulator.model import RobotKind
from syndicate.traffic import footprint, swept
from syndicate.world import Factory, Ladder, Rib, Spar

TRAVEL_TILT = math.radians(45.0)  # between the spars
ENTRY_TILT = math.radians(8.0)  # when the rib slides in to its pivot
TURN_CLEAR = 0.25  # m: the in-place turn happens this far out from the contact pose
TARGET_REACH = 0.0015  # m: how far the target stands into the rib's place
CATCHER_SWING = math.radians(6.0)
CLEARANCE = 0.02  # m: the least gap between two robots' bases the planner accepts
GAP = 0.005  # m between a carrier's base and the spar's face when it grips


def grip_pose(spar_pose: Pose, offset: float, posts_side: float, width: float) -> Pose:
    """Where a carrier stands to grip a spar at ``offset`` m along it: on the face away from
    the posts (``posts_side``: the sign of the posts' local y), facing the spar."""
    d = width / 2 + 0.30 + GAP  # the spar-carrier's base reaches 0.30 m ahead of its centre
    at = spar_pose.compose(Pose(offset, -posts_side * d, 0.0))
    return Pose(at.x, at.y, spar_pose.theta + posts_side * math.pi / 2)


def posts_side(spar: Spar) -> float:
    """+1 if the spar's posts are on its local +y face, -1 if on the -y face."""
    p = spar.posts[0]
    return math.copysign(1.0, spar.pose.relative(Pose(p.x, p.y, 0.0)).y)


@dataclass(frozen=True)
class RibPlan:
    """Every pose of one rib's insertion, in the world frame."""

    rib: str
    side: float  # +1: inserted from +x (rib on the +x side of its posts); -1: from -x
    final: Pose  # the rib's assembled pose (the rib-carrier's too: it holds the rib centred)
    pivot: tuple[float, float]  # the front corner the rib rotates about
    contact: Pose  # the rib turned by the entry tilt about the pivot
    turn: Pose  # where it turns from the travel tilt to the entry tilt
    travel_heading: float
    mouth: tuple[float, float]  # where it enters between the spars
    target: tuple[float, float]  # the catcher's target centre
    catcher: Pose  # the catcher attached: perpendicular to the spar
    catcher_swing: float  # the rotation about the target that brings it there


def rib_plan(
    rib: Rib,
    ladder: Ladder,
    factory: Factory,
    catcher_kind: RobotKind,
    lanes: dict[str, float],
    swing: float = 1.0,
) -> RibPlan:
    """The insertion of ``rib``. The catcher arrives swung out toward the side the rib comes
    from (``swing`` -1: the other side): for the flipped end rib, outside the ladder.
    ``lanes``: the world's (:func:`syndicate.layout.layout`), for the mouths."""
    side = -1.0 if rib.flipped else 1.0
    final = factory.assembled(rib)
    h = rib.length / 2
    f, r = rib.thickness_front / 2, rib.thickness_rear / 2
    pivot = final.apply(-side * f, -h)
    contact = final.rotated_about(*pivot, -side * ENTRY_TILT)
    travel_heading = final.theta - side * TRAVEL_TILT
    clear = turn_clearance(rib, ladder, factory, contact, side, travel_heading)
    along = (math.cos(final.theta) * side * clear, math.sin(final.theta) * side * clear)
    turn = Pose(contact.x + along[0], contact.y + along[1], contact.theta)
    mouth = (lanes["east_mouth_x"] if side > 0 else lanes["west_mouth_x"], turn.y)
    # The target: its centre beside the rear hole, its edge TARGET_REACH into the rib.
    rear_hole = factory.cad_origin.apply(*rib.holes[1])
    rear_spar = rear_spar_of(ladder)
    # Facing the spar from its outer side, as a carrier gripping it does.
    psi = wrap(factory.assembled(rear_spar).theta + posts_side(rear_spar) * math.pi / 2)
    half = catcher_kind.tool.size[1] / 2
    dx = -side * (r + half - TARGET_REACH)
    target = (
        rear_hole[0] + dx * math.cos(final.theta),
        rear_hole[1] + dx * math.sin(final.theta),
    )
    reach = catcher_kind.tool.center[0]
    catcher = Pose(target[0] - reach * math.cos(psi), target[1] - reach * math.sin(psi), psi)
    return RibPlan(
        rib.name,
        side,
        final,
        pivot,
        contact,
        turn,
        travel_heading,
        mouth,
        target,
        catcher,
        swing * side * CATCHER_SWING,
    )


def rib_outline(rib: Rib, at: Pose) -> Polygon:
    """The tapered rib at ``at`` (thicker at the front spar), on the floor."""
    h, f, r = rib.length / 2, rib.thickness_front / 2, rib.thickness_rear / 2
    return Polygon([at.apply(*v) for v in ((-f, -h), (f, -h), (r, h), (-r, h))])


def spar_box(spar: Spar, at: Pose) -> Polygon:
    """The spar's box (its posts aside) at ``at``, on the floor."""
    h, w = spar.length / 2, spar.width / 2
    return Polygon([at.apply(*v) for v in ((-h, -w), (h, -w), (h, w), (-h, w))])


def spar_hull(spar: Spar, at: Pose) -> Polygon:
    """The spar's box grown to cover its posts (they stand proud of its face), at ``at``:
    what a carried spar sweeps, posts and all."""
    h, w = spar.length / 2, spar.width / 2
    posts = [(spar.pose.relative(Pose(p.x, p.y, 0.0)), p.radius) for p in spar.posts]
    lo = min([-w, *(q.y - r for q, r in posts)])
    hi = max([w, *(q.y + r for q, r in posts)])
    x0 = min([-h, *(q.x - r for q, r in posts)])
    x1 = max([h, *(q.x + r for q, r in posts)])
    return Polygon([at.apply(*v) for v in ((x0, lo), (x1, lo), (x1, hi), (x0, hi))])


def part_outline(part: Spar | Rib, at: Pose) -> Polygon:
    """A spar's box or a rib's outline at ``at``."""
    return spar_box(part, at) if isinstance(part, Spar) else rib_outline(part, at)


def spar_outlines(ladder: Ladder, factory: Factory) -> Polygon | MultiPolygon:
    """Both spars with their posts, assembled at the station."""
    shapes = []
    for s in ladder.spars:
        shapes.append(spar_box(s, factory.assembled(s)))
        for p in s.posts:
            c = factory.cad_origin.apply(p.x, p.y)
            shapes.append(Point(c).buffer(p.radius, 32))
    return unary_union(shapes)


def turn_clearance(
    rib: Rib,
    ladder: Ladder,
    factory: Factory,
    contact: Pose,
    side: float,
    travel_heading: float,
    margin: float = 0.001,
) -> float:
    """How far out from its contact pose the rib turns from the travel tilt to the entry
    tilt, so that the turn and the slide in clear every post and spar face by ``margin``:
    :data:`TURN_CLEAR` when that and 3 cm either side of it do, else the middle of the
    widest run of distances that do (ribs set closer together than the default ladder's
    put a neighbour's post where the default turn would be).

    Raises:
        ValueError: no distance up to 1 m clears them.
    """
    spars = spar_outlines(ladder, factory).buffer(margin)
    shapely.prepare(spars)  # asked for every sampled pose of the rib
    ux, uy = math.cos(factory.assembled(rib).theta), math.sin(factory.assembled(rib).theta)

    def clear(d: float) -> bool:
        turn = Pose(contact.x + ux * side * d, contact.y + uy * side * d, contact.theta)
        turning = [
            rib_outline(
                rib, Pose(turn.x, turn.y, contact.theta + (travel_heading - contact.theta) * i / 12)
            )
            for i in range(13)
        ]
        slide = unary_union([rib_outline(rib, turn), rib_outline(rib, contact)]).convex_hull
        return not any(s.intersects(spars) for s in [*turning, slide])

    # The distances that work, every centimetre; the default's when it and a band of
    # 3 cm about it work, else the middle of the widest run (the most room either way).
    if all(clear(TURN_CLEAR + e) for e in (-0.03, 0.0, 0.03)):
        return TURN_CLEAR
    ok = [round(k * 0.01, 2) for k in range(2, 101) if clear(k * 0.01)]
    runs: list[list[float]] = []
    for d in ok:
        if runs and abs(d - runs[-1][-1] - 0.01) < 1e-9:
            runs[-1].append(d)
        else:
            runs.append([d])
    if not runs:
        raise ValueError(
            f"{rib.name}: no place between the spars to turn it in, clear of the posts"
        )
    best = max(runs, key=len)
    return (best[0] + best[-1]) / 2


def rear_spar_of(ladder: Ladder) -> Spar:
    """The spar the ribs' rear ends (local +y) meet: the one at larger CAD y."""
    return max(ladder.spars, key=lambda s: s.pose.y)


def catcher_start(plan: RibPlan) -> Pose:
    """Where the catcher comes down to: turned by the swing about the target."""
    return plan.catcher.rotated_about(*plan.target, -plan.catcher_swing)


def catcher_sweep(plan: RibPlan, kind: RobotKind, row_y: float) -> Polygon | MultiPolygon:
    """The floor the catcher's base covers attaching and detaching: down from its row, the
    rotation about the target (sampled), and straight back up."""
    start = catcher_start(plan)
    above = Pose(start.x, row_y, start.theta)
    turning = [
        footprint(kind, start.rotated_about(*plan.target, plan.catcher_swing * i / 8))
        for i in range(9)
    ]
    back = Pose(plan.catcher.x, row_y, plan.catcher.theta)
    return unary_union([swept(kind, above, start), *turning, swept(kind, plan.catcher, back)])


def rib_carrier_sweep(plan: RibPlan, kind: RobotKind, road_y: float) -> Polygon | MultiPolygon:
    """The floor the rib-carrier's base covers inserting the rib (holding it centred, as
    :func:`syndicate.ribs.insert_rib` drives it): up from the rib road at the mouth,
    between the spars to where the rib turns and on to its contact, the rotation about
    the pivot into place, then back out along its row and down to the road."""
    on_road = Pose(plan.mouth[0], road_y, plan.travel_heading)
    travel = Pose(plan.mouth[0], plan.mouth[1], plan.travel_heading)
    turning = Pose(plan.turn.x, plan.turn.y, plan.travel_heading)
    legs = [(on_road, travel), (travel, turning), (turning, plan.turn), (plan.turn, plan.contact)]
    out = Pose(plan.mouth[0], plan.final.y, plan.final.theta)
    legs += [(plan.final, out), (out, Pose(plan.mouth[0], road_y, plan.final.theta))]
    turn = wrap(plan.final.theta - plan.contact.theta)
    rotation = [
        footprint(kind, plan.contact.rotated_about(*plan.pivot, turn * i / 8)) for i in range(9)
    ]
    return unary_union([*(swept(kind, a, b) for a, b in legs), *rotation])


def in_the_way(
    sweep: Polygon | MultiPolygon, carriers: dict[str, Pose], kind: RobotKind
) -> list[str]:
    """The carriers whose bases come closer than :data:`CLEARANCE` to ``sweep``."""
    grown = sweep.buffer(CLEARANCE)
    return sorted(n for n, p in carriers.items() if footprint(kind, p).intersects(grown))


def alternative_hold(
    spar: Spar,
    spar_pose: Pose,
    now: Polygon | MultiPolygon,
    later: list[Polygon | MultiPolygon],
    others: list[Pose],
    old: float,
    kind: RobotKind,
    step: float = 0.01,
    margin: float = 0.15,
) -> float:
    """An alternative hold (offset along the spar, m) for a carrier in the catcher's way.

    It must be clear of the catcher now (``now``) and of the carriers holding the
    spar (``others``, the one in the way included: it lets go only after). Among
    those, holds clear of the catcher's later sweeps (``later``) are preferred
    (fewer shuffles to come), then the one nearest the old hold ``old``.

    Raises:
        ValueError: no hold on the spar is clear.
    """
    side = posts_side(spar)
    bases = [footprint(kind, p).buffer(CLEARANCE) for p in others]
    blocked_now = now.buffer(CLEARANCE)
    blocked_later = unary_union(later).buffer(CLEARANCE) if later else None
    best: tuple[int, float, float] | None = None
    n = int((spar.length - 2 * margin) / step)
    for i in range(n + 1):
        off = -spar.length / 2 + margin + i * step
        base = footprint(kind, grip_pose(spar_pose, off, side, spar.width))
        if base.intersects(blocked_now) or any(base.intersects(b) for b in bases):
            continue
        future = 1 if blocked_later is not None and base.intersects(blocked_later) else 0
        key = (future, abs(off - old), off)
        if best is None or key < best:
            best = key
    if best is None:
        raise ValueError(f"no hold on {spar.name} is clear of the rib-catcher and the carriers")
    return best[2]
