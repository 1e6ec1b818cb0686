"""Planar rigid motion (SE(2)): poses, twists, exact integration and its inverse.

Poses are (x, y, theta) in metres and radians, in the world frame. A twist is
a body-frame velocity (vx, vy, omega) in m/s and rad/s: an omnidirectional
base commanded with a constant twist moves on a circular arc (or a line),
which :func:`integrate` computes in closed form, so the simulator adds no
integration error. :func:`twist_to` is its exact inverse: the constant twist
that takes one pose to another in a given time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def wrap(angle: float) -> float:
    """An angle in (-pi, pi]."""
    a = math.fmod(angle + math.pi, 2 * math.pi)
    if a <= 0:
        a += 2 * math.pi
    return a - math.pi


@dataclass(frozen=True, slots=True)
class Pose:
    """A planar pose: position (m) and heading (rad)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def compose(self, other: Pose) -> Pose:
        """This pose followed by ``other`` given in this pose's frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.theta + other.theta,
        )

    def inverse(self) -> Pose:
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose(-c * self.x - s * self.y, s * self.x - c * self.y, -self.theta)

    def relative(self, other: Pose) -> Pose:
        """``other`` expressed in this pose's frame."""
        return self.inverse().compose(other)

    def apply(self, x: float, y: float) -> tuple[float, float]:
        """A point given in this pose's frame, in the world frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return self.x + c * x - s * y, self.y + s * x + c * y

    def rotated_about(self, px: float, py: float, angle: float) -> Pose:
        """This pose rotated rigidly by ``angle`` about the point (px, py)."""
        c, s = math.cos(angle), math.sin(angle)
        dx, dy = self.x - px, self.y - py
        return Pose(px + c * dx - s * dy, py + s * dx + c * dy, self.theta + angle)

    def distance(self, other: Pose) -> float:
        return math.hypot(self.x - other.x, self.y - other.y)

    def angle_to(self, other: Pose) -> float:
        """Heading difference ``other - self``, wrapped to (-pi, pi]."""
        return wrap(other.theta - self.theta)


def _arc(dtheta: float) -> tuple[float, float]:
    """(sin(d)/d, (1 - cos(d))/d), accurate near d = 0."""
    if abs(dtheta) < 1e-6:
        return 1.0 - dtheta * dtheta / 6.0, dtheta / 2.0
    return math.sin(dtheta) / dtheta, (1.0 - math.cos(dtheta)) / dtheta


def integrate(pose: Pose, vx: float, vy: float, omega: float, dt: float) -> Pose:
    """Where a constant body twist (vx, vy, omega) takes ``pose`` in ``dt`` seconds, exactly;
    the heading wrapped to (-pi, pi]."""
    d = omega * dt
    a, b = _arc(d)
    bx = (a * vx - b * vy) * dt
    by = (b * vx + a * vy) * dt
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    theta = pose.theta + d
    if not -math.pi < theta <= math.pi:  # a heading stays in (-pi, pi]: wrapped as it crosses
        theta = wrap(theta)
    return Pose(pose.x + c * bx - s * by, pose.y + s * bx + c * by, theta)


def twist_to(pose: Pose, goal: Pose, dt: float) -> tuple[float, float, float]:
    """The constant body twist that takes ``pose`` exactly to ``goal`` in ``dt`` seconds."""
    rel = pose.relative(goal)
    d = wrap(rel.theta)
    a, b = _arc(d)
    det = a * a + b * b
    # Invert [[a, -b], [b, a]]: the displacement of a unit-time twist.
    vx = (a * rel.x + b * rel.y) / det / dt
    vy = (-b * rel.x + a * rel.y) / det / dt
    return vx, vy, d / dt
