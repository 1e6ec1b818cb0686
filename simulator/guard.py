"""What a commanded twist may do to a robot: its kind's limits, a deadline, a group held together.

Every twist the simulator (and a real robot's driver) applies passes through here first,
so that no fault upstream (a dashing controller, a forged or corrupt command, a frozen
process, a bus that stalls) can move a robot beyond what its kind allows:

- :func:`bound`: a twist that is not finite, or asks for more than :data:`DROP_OVER` times
  its kind's speed or turn rate, is refused (a sender that broken is not obeyed at all);
  one a little over is scaled back onto the limits, direction kept. Either is counted.
- :class:`CommandGuard`: per world, the twist in force each step.

  * Speeding up is bounded by the kind's accelerations (the whole twist scaled, so the
    robot keeps to the line or arc it was told); braking is not bounded: a base that is
    told to stop stops, as a real one's emergency stop does.
  * A robot whose last moving command is older than the deadline (a few control periods)
    is stopped: its command is *stale* until a new one arrives.
  * Robots that hold one part together are a rigid group: when any member is stale, every
    member is *held* (stopped) until all of them are fresh again, so a formation never
    stretches while a part is held. The poses say which robots are held, so that their
    controllers re-time their plans from where the robots are (no catching up).
  * Speed-ups within a group are scaled by one factor for all, keeping it rigid.

Units: m/s, rad/s, s.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Protocol

Twist = tuple[float, float, float]
STILL: Twist = (0.0, 0.0, 0.0)
# A command up to this many times its kind's limits is scaled back onto them; beyond, it is
# refused: no working controller asks for that, so the sender is taken to be broken.
DROP_OVER = 1.5
# Within this (relative) of a limit, a twist is on it: the controller's own exact
# arithmetic lands on the limit give or take rounding.
SLACK = 1e-6


class Limits(Protocol):
    """A kind's limits, as :class:`simulator.model.RobotKind` has them."""

    max_speed: float  # m/s
    max_accel: float  # m/s^2
    max_turn_rate: float  # rad/s
    max_turn_accel: float  # rad/s^2
    drive: str  # "omni", or "differential": it moves along its heading only


def over_limit(twist: Twist, kind: Limits) -> float:
    """How far a twist asks beyond its kind's limits: the larger of speed over max speed and
    turn rate over max turn rate (1.0: on a limit; nan/inf for a value not finite)."""
    vx, vy, w = twist
    return max(math.hypot(vx, vy) / kind.max_speed, abs(w) / kind.max_turn_rate)


def bound(twist: Twist, kind: Limits) -> tuple[Twist | None, str]:
    """A commanded twist made safe for ``kind``.

    Returns:
        (twist, what was done): the twist as given and ``""``; scaled onto the limits and
        ``"clamped"``; or None and the reason it is refused (not finite, or beyond
        :data:`DROP_OVER` times a limit).
    """
    if not all(math.isfinite(c) for c in twist):
        return None, f"not finite: {twist}"
    ratio = over_limit(twist, kind)
    if ratio <= 1.0 + SLACK:
        return twist, ""
    if ratio > DROP_OVER:
        return None, f"{ratio:.3g} times the kind's limits"
    return (twist[0] / ratio, twist[1] / ratio, twist[2] / ratio), "clamped"


def speed_up_scale(old: Twist, new: Twist, kind: Limits, dt: float) -> float:
    """The factor (<= 1) that bounds the step from ``old`` to ``new`` by the kind's
    accelerations over ``dt``: only the growth of speed and of turn rate is bounded."""
    scale = 1.0
    v_old, v_new = math.hypot(old[0], old[1]), math.hypot(new[0], new[1])
    room = v_old + kind.max_accel * dt * (1 + SLACK)
    if v_new > room:
        scale = room / v_new
    w_old, w_new = abs(old[2]), abs(new[2])
    room = w_old + kind.max_turn_accel * dt * (1 + SLACK)
    if w_new > room:
        scale = min(scale, room / w_new)
    return scale


@dataclass
class GuardCounts:
    """What the guard did, for the run's report."""

    clamped: int = 0  # commands scaled back onto the limits
    refused: Counter[str] = field(default_factory=Counter)  # by sender
    slowed: int = 0  # steps a speed-up was bounded by the accelerations
    stale_stops: int = 0  # times a robot was stopped for want of a fresh command
    held_steps: int = 0  # robot-steps stopped because the robot or its group was held
    worst_ratio: float = 0.0  # the largest command received over its kind's limits
    lateral_dropped: int = 0  # sideways parts a differential base was asked and did not do


@dataclass
class _Command:
    twist: Twist = STILL  # what was last commanded, bounded
    at: float = -math.inf  # when it came (the world's time)
    stale: bool = False


class Guarded(Protocol):
    """A robot as the guard sees it (:class:`simulator.world.SimRobot`)."""

    name: str
    kind: Limits
    twist: Twist  # the twist in force: set by the guard each step


class CommandGuard:
    """The twist in force for each robot of a world, step by step (see the module's
    docstring).

    Args:
        deadline: seconds after which a moving command is stale (the robot stops).
    """

    def __init__(self, deadline: float) -> None:
        if not deadline > 0:
            raise ValueError(f"deadline must be > 0 s, got {deadline}")
        self.deadline = deadline
        self.counts = GuardCounts()
        self._commands: dict[str, _Command] = {}
        self.held: set[str] = set()  # robots stopped now: stale or in a held group

    def command(self, robot: Guarded, twist: Twist, now: float, sender: str = "") -> bool:
        """Take a commanded twist for ``robot`` at world time ``now``; False if refused (the
        command before stays in force, and goes stale)."""
        if robot.kind.drive == "differential" and twist[1]:
            # Its wheels cannot: dropped, as a differential base's driver drops linear.y.
            self.counts.lateral_dropped += 1
            twist = (twist[0], 0.0, twist[2])
        ratio = over_limit(twist, robot.kind)
        if not math.isnan(ratio):
            self.counts.worst_ratio = max(self.counts.worst_ratio, ratio)
        bounded, what = bound(twist, robot.kind)
        if bounded is None:
            self.counts.refused[sender or "?"] += 1
            return False
        if what:
            self.counts.clamped += 1
        c = self._commands.setdefault(robot.name, _Command())
        c.twist, c.at, c.stale = bounded, now, False
        return True

    def expire(self) -> None:
        """Every moving command stale now (the bus is lost: no fresh one can come)."""
        for c in self._commands.values():
            if not c.stale and c.twist != STILL:
                c.stale = True
                self.counts.stale_stops += 1

    def stop(self, robot: Guarded) -> None:
        """Stop ``robot`` now (its driver's own decision: a switch, a loss)."""
        self._commands[robot.name] = _Command()
        robot.twist = STILL

    def apply(
        self,
        robots: Mapping[str, Guarded],
        groups: Iterable[set[str]],
        now: float,
        dt: float,
        external: Collection[str] = (),
    ) -> None:
        """Set each robot's twist in force for the step from ``now`` to ``now + dt``.

        Args:
            robots: every robot, by name.
            groups: sets of robots that move as one (holding one part), disjoint.
            external: robots whose motion is not integrated here (a real robot's twin):
                their commands drive their own base, whose driver bounds them, so their
                speed-ups do not slow the rest of their group (the group keeps pace with
                them through its plan instead).
        """
        for c in self._commands.values():
            if not c.stale and c.twist != STILL and now - c.at > self.deadline + 1e-9:
                c.stale = True
                self.counts.stale_stops += 1
        held = {n for n, c in self._commands.items() if c.stale}
        grouped: dict[str, set[str]] = {}
        for g in groups:
            for n in g:
                grouped[n] = g
            if held & g:
                held |= g
        self.held = held
        self.counts.held_steps += len(held)
        wants: dict[str, Twist] = {}
        scales: dict[str, float] = {}
        for name, r in robots.items():
            c = self._commands.get(name)
            want = STILL if c is None or name in held else c.twist
            wants[name] = want
            scales[name] = speed_up_scale(r.twist, want, r.kind, dt) if want != STILL else 1.0
        for name, r in robots.items():
            want, g = wants[name], grouped.get(name)
            s = min((scales[m] for m in g if m not in external), default=1.0) if g else scales[name]
            if s < 1.0:
                self.counts.slowed += 1
                want = (want[0] * s, want[1] * s, want[2] * s)
            r.twist = want
