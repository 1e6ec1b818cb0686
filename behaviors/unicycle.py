"""Driving a differential-drive base (a unicycle): it moves along its heading and turns.

- :func:`track`: the tracking law for a plan that is feasible for it, after Kanayama et
  al. (1990): the forward speed from the plan's and the error ahead, the turn rate from
  the plan's, the heading error and the error sideways, which it can only take out by
  steering while it moves.
- :class:`Approach`: a proportional approach to a pose (the real/sim switch's, and the
  controller's finish when what is left of a plan is sideways): to the point first,
  turned to face it (forward or back) and driving with its heading corrected, then the
  turn to the heading.

The plans such a base can follow, and the route that makes one feasible, are
:mod:`behaviors.plans`' (:func:`~behaviors.plans.differential_route`).
"""

from __future__ import annotations

import math

from simulator.geometry import Pose, wrap

# The sideways gain (1/m^2), times the speed: with a heading gain of 3/s the sideways error
# settles like a second-order system of natural frequency v * sqrt(KY) and damping
# 3 / (2 v sqrt(KY)): at 0.4 m/s 1.8 rad/s and 0.84, at 0.3 m/s 1.3 rad/s and 1.1.
KY = 20.0
FACE_RAD = math.radians(3.0)  # an approach drives once it faces its way within this


def track(
    feedforward: tuple[float, float, float], error: Pose, gain: float
) -> tuple[float, float, float]:
    """The body twist (vx, 0, omega) that follows a plan.

    Args:
        feedforward: the plan's own twist now, in the robot's body frame (its sideways
            part is 0 for a feasible plan, and not used).
        error: where the plan is now, in the robot's body frame.
        gain: the gain on the errors ahead and of heading (1/s).
    """
    v_plan, _, w_plan = feedforward
    v = v_plan * math.cos(error.theta) + gain * error.x
    w = w_plan + v_plan * KY * error.y + gain * math.sin(error.theta)
    return v, 0.0, w


class Approach:
    """A proportional approach to a goal seen in the robot's body frame.

    Args:
        differential: the base's drive is differential (else it is omnidirectional: it goes
            straight there turning as it goes).
        gain: 1/s; ``v_max`` m/s and ``w_max`` rad/s bound it.
        tol_m, tol_rad: within these it is there.
        redrive_m: a differential base that reached the point and turns to its heading
            drives to it again only once it has drifted further than this (its speed's
            noise while turning), so that it does not chase the noise.
    """

    def __init__(
        self,
        differential: bool,
        gain: float,
        v_max: float,
        w_max: float,
        tol_m: float,
        tol_rad: float,
        redrive_m: float,
    ) -> None:
        self.differential = differential
        self.gain, self.v_max, self.w_max = gain, v_max, w_max
        self.tol_m, self.tol_rad, self.redrive_m = tol_m, tol_rad, redrive_m
        self.reached = False  # a differential base: the point reached, turning now

    def twist(self, d: Pose) -> tuple[float, float, float] | None:
        """The twist toward the goal ``d`` (in the body frame); None once there."""
        err = math.hypot(d.x, d.y)
        turn = max(-self.w_max, min(self.w_max, self.gain * wrap(d.theta)))
        if not self.differential:
            if err < self.tol_m and abs(d.theta) < self.tol_rad:
                return None
            v = min(self.v_max, self.gain * err)
            vx, vy = (d.x / err * v, d.y / err * v) if err > 1e-9 else (0.0, 0.0)
            return vx, vy, turn
        if err > (self.redrive_m if self.reached else self.tol_m):
            self.reached = False
            bearing = math.atan2(d.y, d.x)
            back = abs(bearing) > math.pi / 2  # backing up turns less
            off = wrap(bearing - math.pi) if back else bearing
            w = max(-self.w_max, min(self.w_max, self.gain * off))
            if abs(off) > FACE_RAD:
                return 0.0, 0.0, w
            v = min(self.v_max, self.gain * err) * math.cos(off)
            return (-v if back else v), 0.0, w
        self.reached = True
        return None if abs(d.theta) < self.tol_rad else (0.0, 0.0, turn)
