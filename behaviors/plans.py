"""Motion plans: where a robot should be at each time, within its velocity and acceleration limits.

A plan is a trapezoidal (or triangular) profile of one scalar, a distance
along a line or an angle about a point, mapped to poses from the robot's
start pose. The controller tracks the plan exactly: every control step it
commands the constant twist that reaches the plan's pose at the next step
(:func:`simulator.geometry.twist_to`), so in lockstep the robot is *on* the
plan at every step, and between steps it moves on the same line or circle.

Members of a group share one profile and one start time (the group
primitives compute them from every member's limits), so the group stays rigid
during the motion, not only at its ends.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from simulator.geometry import Pose, wrap


@dataclass(frozen=True)
class Profile:
    """A trapezoidal profile of one scalar from 0 to ``total`` (sign included).

    Args:
        total: the distance (m) or angle (rad) to cover; negative goes backwards.
        vmax: the largest rate (> 0).
        amax: the largest acceleration (> 0).
    """

    total: float
    vmax: float
    amax: float

    def __post_init__(self) -> None:
        if self.vmax <= 0 or self.amax <= 0:
            raise ValueError(f"profile limits must be > 0, got vmax={self.vmax}, amax={self.amax}")

    @property
    def _peak(self) -> float:
        return min(self.vmax, math.sqrt(abs(self.total) * self.amax))

    @property
    def duration(self) -> float:
        """Seconds from start to stop."""
        d = abs(self.total)
        if d == 0:
            return 0.0
        v = self._peak
        return d / v + v / self.amax

    def at(self, t: float) -> float:
        """The scalar at ``t`` seconds after the start (clamped to [0, duration])."""
        d, sign = abs(self.total), math.copysign(1.0, self.total)
        if d == 0 or t <= 0:
            return 0.0
        T = self.duration
        if t >= T:
            return self.total
        v, a = self._peak, self.amax
        ta = v / a
        if t < ta:
            s = 0.5 * a * t * t
        elif t <= T - ta:
            s = 0.5 * a * ta * ta + v * (t - ta)
        else:
            r = T - t
            s = d - 0.5 * a * r * r
        return sign * s


def _rest_of(profile: Profile, s: float) -> Profile:
    """The profile over what is left after ``s``, from rest, with the same limits."""
    return Profile(profile.total - s, profile.vmax, profile.amax)


def _near(s: float, total: float) -> float:
    """``s`` kept within the plan's span (0 to ``total``, either sign)."""
    return min(max(s, min(0.0, total)), max(0.0, total))


@dataclass(frozen=True)
class LinePlan:
    """Straight line by (dx, dy) in the world frame, heading held."""

    dx: float
    dy: float
    profile: Profile

    def pose(self, start: Pose, t: float) -> Pose:
        return self.pose_at(start, self.profile.at(t))

    def pose_at(self, start: Pose, s: float) -> Pose:
        """The pose ``s`` metres along the line."""
        length = math.hypot(self.dx, self.dy)
        f = s / length if length else 0.0
        return Pose(start.x + f * self.dx, start.y + f * self.dy, start.theta)

    def progress(self, start: Pose, pose: Pose, near: float) -> float:
        """How far along the line ``pose`` is (its projection), within the plan."""
        length = math.hypot(self.dx, self.dy)
        if not length:
            return 0.0
        along = ((pose.x - start.x) * self.dx + (pose.y - start.y) * self.dy) / length
        return _near(math.copysign(along, self.profile.total), self.profile.total)

    def rest(self, start: Pose, s: float) -> tuple[LinePlan, Pose]:
        """What is left after ``s``, from rest: the plan and its start pose."""
        length = math.hypot(self.dx, self.dy)
        f = 1.0 - abs(s) / length if length else 0.0
        left = _rest_of(self.profile, s)
        return LinePlan(f * self.dx, f * self.dy, left), self.pose_at(start, s)


@dataclass(frozen=True)
class RotatePlan:
    """Rotation in place by ``profile.total`` radians."""

    profile: Profile

    def pose(self, start: Pose, t: float) -> Pose:
        return self.pose_at(start, self.profile.at(t))

    def pose_at(self, start: Pose, s: float) -> Pose:
        return Pose(start.x, start.y, start.theta + s)

    def progress(self, start: Pose, pose: Pose, near: float) -> float:
        """How far it has turned (the heading, unwrapped about ``near``)."""
        turned = near + wrap(pose.theta - start.theta - near)
        return _near(turned, self.profile.total)

    def rest(self, start: Pose, s: float) -> tuple[RotatePlan, Pose]:
        return RotatePlan(_rest_of(self.profile, s)), self.pose_at(start, s)


@dataclass(frozen=True)
class RotateAboutPlan:
    """Rotation about the point (px, py) by ``profile.total`` radians: the base
    translates on the circle and turns at the same rate, so everything rigidly
    attached to it rotates about the point."""

    px: float
    py: float
    profile: Profile

    def pose(self, start: Pose, t: float) -> Pose:
        return self.pose_at(start, self.profile.at(t))

    def pose_at(self, start: Pose, s: float) -> Pose:
        return start.rotated_about(self.px, self.py, s)

    def progress(self, start: Pose, pose: Pose, near: float) -> float:
        """How far it has turned about the point (from its heading, which turns with it,
        unwrapped about ``near``: as exact near the point as far from it)."""
        turned = near + wrap(pose.theta - start.theta - near)
        return _near(turned, self.profile.total)

    def rest(self, start: Pose, s: float) -> tuple[RotateAboutPlan, Pose]:
        return RotateAboutPlan(self.px, self.py, _rest_of(self.profile, s)), self.pose_at(start, s)


Plan = LinePlan | RotatePlan | RotateAboutPlan

# ------------------------------------------------------- differential-drive bases
#
# A differential-drive base moves along its heading and turns: a line is feasible for it
# only along its heading (forward or back), a rotation about a point only about a point on
# its axle line (its body y axis). Within these (m), a plan counts as feasible: a line's
# sideways part over its length, a pole's offset along the heading.
LATERAL_TOL_M = 1e-3


def sideways_m(start: Pose, dx: float, dy: float) -> float:
    """How far a line by (dx, dy) from ``start`` goes sideways of its heading (m)."""
    return abs(-math.sin(start.theta) * dx + math.cos(start.theta) * dy)


def off_axle_m(start: Pose, px: float, py: float) -> float:
    """How far (px, py) lies ahead of or behind ``start``'s axle line (m): 0 for a point a
    differential base can rotate about."""
    return abs(math.cos(start.theta) * (px - start.x) + math.sin(start.theta) * (py - start.y))


def differential_trouble(
    start: Pose, line: tuple[float, float] | None = None, about: tuple[float, float] | None = None
) -> str:
    """Why a differential base at ``start`` cannot follow a line by ``line`` (dx, dy) or a
    rotation ``about`` a point ("" if it can)."""
    if line is not None and (side := sideways_m(start, *line)) > LATERAL_TOL_M:
        return (
            f"a line of {math.hypot(*line):.3f} m goes {side:.3f} m sideways of its heading "
            f"({math.degrees(start.theta):.1f} deg)"
        )
    if about is not None and (off := off_axle_m(start, *about)) > LATERAL_TOL_M:
        return (
            f"({about[0]:.3f}, {about[1]:.3f}) is {off:.3f} m off its axle line, ahead of it "
            "or behind: it turns only about a point on the line through its wheels"
        )
    return ""


def facing(start: Pose, x: float, y: float) -> float:
    """The heading a differential base drives from ``start`` to (x, y) with: along the
    line, forward or backward, whichever is the smaller turn from its heading (its own
    heading for a point within :data:`LATERAL_TOL_M`)."""
    dx, dy = x - start.x, y - start.y
    if math.hypot(dx, dy) <= LATERAL_TOL_M:
        return start.theta
    ahead = math.atan2(dy, dx)
    turn = math.atan2(math.sin(ahead - start.theta), math.cos(ahead - start.theta))
    if abs(turn) > math.pi / 2:  # backing up turns less
        turn -= math.copysign(math.pi, turn)
    return start.theta + turn


def differential_route(start: Pose, goal: Pose) -> list[Pose]:
    """A taxi-cab move from ``start`` to ``goal`` as a differential base does it: turn in
    place to face along the line (:func:`facing`), drive it, turn to the goal's heading.
    Legs that do nothing are left out; each leg is a line along its heading or a turn."""
    theta = facing(start, goal.x, goal.y)
    legs = [Pose(start.x, start.y, theta), Pose(goal.x, goal.y, theta), goal]
    out, at = [], start
    for leg in legs:
        if at.distance(leg) > 1e-9 or abs(wrap(leg.theta - at.theta)) > 1e-9:
            out.append(leg)
            at = leg
    return out


def rotation_limits(members: list[tuple[float, float, float, float, float]]) -> tuple[float, float]:
    """The angular rate and acceleration a group may rotate with about a point.

    Args:
        members: per member (r, max_speed, max_accel, max_turn_rate, max_turn_accel),
            r its distance to the point (m).

    Returns:
        (omega, alpha): omega is at most every member's max turn rate and
        satisfies V_max >= omega * r for every member; alpha likewise with
        the accelerations.

    Raises:
        ValueError: no members.
    """
    if not members:
        raise ValueError("a group needs at least one member")
    omega = min(min(w, v / r if r > 1e-9 else math.inf) for r, v, _a, w, _al in members)
    alpha = min(min(al, a / r if r > 1e-9 else math.inf) for r, _v, a, _w, al in members)
    return omega, alpha


def translation_limits(members: list[tuple[float, float]]) -> tuple[float, float]:
    """(speed, accel) a group may translate with: the smallest of its members' (max_speed,
    max_accel)."""
    if not members:
        raise ValueError("a group needs at least one member")
    return min(v for v, _ in members), min(a for _, a in members)


def pole(initial: Pose, final: Pose) -> tuple[float, float, float] | None:
    """The fixed point and angle of the rigid motion taking ``initial`` to ``final``.

    Returns:
        (px, py, angle), or None for a pure translation (no pole).
    """
    angle = math.atan2(math.sin(final.theta - initial.theta), math.cos(final.theta - initial.theta))
    if abs(angle) < 1e-9:
        return None
    # final = R(angle) (initial - p) + p  =>  (I - R) p = final - R initial
    c, s = math.cos(angle), math.sin(angle)
    bx = final.x - (c * initial.x - s * initial.y)
    by = final.y - (s * initial.x + c * initial.y)
    a11, a12, a21, a22 = 1 - c, s, -s, 1 - c
    det = a11 * a22 - a12 * a21
    return (a22 * bx - a12 * by) / det, (-a21 * bx + a11 * by) / det, angle
