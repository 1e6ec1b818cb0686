"""A stand-in for a physical robot: it behaves like hardware, not like our simulator.

What makes it hardware-like, each configurable (:class:`StandInParams`) and
every random draw from one generator seeded with ``seed`` (the same seed, the
same run):

- its own frame: it reports its pose in its odometry frame, whose origin is
  ``frame`` in the station's frame (the transform a switch must know or fit);
- its own clock: its timestamps are ``offset + (1 + drift) * t``, ``t`` the
  true time (the time a switch must relate to the bus clock);
- actuation that does not follow commands exactly: the body twist it
  achieves follows the commanded one with a first-order lag (time constant
  ``lag_s``), scaled by ``gain``, plus a constant ``bias`` and white noise of
  ``noise`` standard deviation;
- a command watchdog, as real bases have: when no command has arrived for
  ``watchdog_s`` it commands itself to stop;
- optionally a differential drive (``differential``): it moves along its heading and
  turns, and the sideways part of a command is dropped, as such a base's driver does.

The pose stream's rate, transport delay and heartbeat belong to the process
that serves it (:mod:`simulator.realbot`); this class is the physics, driven
by :meth:`StandIn.step` with true time.
"""

from __future__ import annotations

import logging
import math
import random
from dataclasses import dataclass, field

from simulator.geometry import Pose, integrate
from simulator.guard import Limits, bound

log = logging.getLogger("simulator.standin")


@dataclass(frozen=True)
class StandInParams:
    """How the stand-in differs from an ideal base (units in the names: m, rad, s)."""

    start: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))  # station frame
    frame: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))  # its odom origin
    clock_offset_s: float = 0.0
    clock_drift: float = 0.0  # fraction: 1e-4 is 100 ppm fast
    lag_s: float = 0.05
    gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, m/s, rad/s
    noise: tuple[float, float, float] = (0.001, 0.001, 0.001)  # m/s, m/s, rad/s (1 sigma)
    watchdog_s: float = 0.25
    seed: int = 0
    # The kind it plays (simulator.model.RobotKind): its commands bounded by the kind's
    # limits, as a real base's driver bounds them (simulator.guard.bound). None: not.
    limits: Limits | None = None
    # A differential-drive base: the sideways part of a command is not done (a real one's
    # driver drops linear.y), and counted (StandIn.lateral_dropped).
    differential: bool = False

    def __post_init__(self) -> None:
        for name in ("lag_s", "watchdog_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.clock_drift > -1:
            raise ValueError(f"clock_drift must be > -1, got {self.clock_drift}")
        if min(self.noise) < 0:
            raise ValueError(f"noise must be >= 0, got {self.noise}")


class StandIn:
    """The stand-in's physics: commands in, the true pose and its own odometry out."""

    def __init__(self, params: StandInParams | None = None) -> None:
        self.params = params or StandInParams()
        self.true_pose = self.params.start  # station frame: what a test may compare with
        self.velocity = (0.0, 0.0, 0.0)  # the achieved body twist
        self.commanded = (0.0, 0.0, 0.0)
        self.last_command: float | None = None  # true time of the last command
        self.stopped_by_watchdog = 0  # how many times the watchdog stopped it
        self.clamped = 0  # commands scaled back onto its kind's limits
        self.refused = 0  # commands refused: not finite, or far beyond the limits
        self.lateral_dropped = 0  # sideways commands a differential base did not do
        self.time = 0.0  # true time
        self._rng = random.Random(self.params.seed)

    def command(self, vx: float, vy: float, omega: float) -> bool:
        """A body twist (m/s, m/s, rad/s), held until the next or the watchdog; bounded by
        its kind's limits if it has some (False: refused, the command before holds)."""
        twist: tuple[float, float, float] | None = (vx, vy, omega)
        if self.params.limits is not None:
            twist, what = bound((vx, vy, omega), self.params.limits)
            if twist is None:
                self.refused += 1
                return False
            self.clamped += what == "clamped"
        if self.params.differential and twist[1] != 0.0:
            if not self.lateral_dropped:  # said once; the count says how many since
                log.warning(
                    "stand-in: a differential base drops the sideways part of its commands "
                    "(%.3f m/s asked); counted in lateral_dropped",
                    twist[1],
                )
            self.lateral_dropped += 1
            twist = (twist[0], 0.0, twist[2])
        self.commanded = twist
        self.last_command = self.time
        return True

    def stop(self) -> None:
        self.command(0.0, 0.0, 0.0)

    def step(self, dt: float) -> None:
        """Advance true time by ``dt`` seconds."""
        if dt <= 0:
            return
        p = self.params
        if (
            self.last_command is not None
            and self.time - self.last_command > p.watchdog_s
            and self.commanded != (0.0, 0.0, 0.0)
        ):
            self.commanded = (0.0, 0.0, 0.0)
            self.stopped_by_watchdog += 1
        # First-order lag toward what the gains and bias make of the command.
        k = 1.0 - math.exp(-dt / p.lag_s) if p.lag_s > 0 else 1.0
        target = [
            g * c + (b if c != 0.0 else 0.0) for g, c, b in zip(p.gain, self.commanded, p.bias)
        ]
        v = [v0 + k * (t - v0) for v0, t in zip(self.velocity, target)]
        self.velocity = (v[0], v[1], v[2])
        moving = any(abs(c) > 0 for c in self.commanded) or any(abs(x) > 1e-9 for x in v)
        noisy = [x + self._rng.gauss(0.0, s) for x, s in zip(v, p.noise)] if moving else list(v)
        if p.differential:  # its wheels roll along its heading: it does not slip sideways
            noisy[1] = 0.0
        self.true_pose = integrate(self.true_pose, noisy[0], noisy[1], noisy[2], dt)
        self.time += dt

    def clock(self, t: float | None = None) -> float:
        """Its own clock's reading at true time ``t`` (now by default)."""
        p = self.params
        return p.clock_offset_s + (1.0 + p.clock_drift) * (self.time if t is None else t)

    def odometry(self) -> Pose:
        """Its pose in its own frame (what it reports)."""
        return self.params.frame.relative(self.true_pose)
