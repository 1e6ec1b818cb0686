"""The real/sim switch as TDL tasks (the paper's section IX, its combined design).

A simulated robot and a real one have different names. :func:`switch_to_real`
first drives the real robot to where the simulated one is (through the
transform between the environments, a closed loop on the real robot's own
odometry: :func:`bring_real_to`); then the simulator moves the simulated
robot onto the real one's transformed pose and, from then on, the simulated
robot tracks the real one while its one controller's twists drive the real
one (:class:`simulator.messages.SwitchToReal`). It keeps its simulated role:
what it holds, its grabs, its collisions. :func:`switch_to_sim` returns it to
integrating its commanded twist from where the real robot was: no jump.

:func:`fit_frame` estimates the transform instead of taking it: the real
robot is driven to three or more points of its own frame, and at each its
odometry is paired with where it is seen in the station (a motion-capture
system; for the stand-in, its truth), for a least-squares fit with its
residual.

A real robot that stops reporting is stopped; the motion under way fails with
:class:`behaviors.RealRobotLost`, which a handler may take (switch back to
simulation and go on).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from behaviors.unicycle import Approach
from simulator import messages as M
from simulator.frames import TransformFit, fit_transform
from simulator.geometry import Pose, wrap
from simulator.tracking import PRESENCE_S
from tdl import TaskException, command, goal

GAIN = 1.5  # 1/s: the approach's proportional gain
V_MAX, W_MAX = 0.2, 0.4  # m/s, rad/s: how fast it approaches
TOL_M, TOL_RAD = 0.0003, math.radians(0.02)
PERIOD = 0.02  # s between commands
# An approach's timeout, scaled to it: its way at V_MAX (and its turn at W_MAX), twice
# over for the slow final metres of the proportional approach, plus APPROACH_MARGIN_S;
# APPROACH_START_S for the robot to be heard at all.
APPROACH_MARGIN_S = 20.0
APPROACH_START_S = 10.0


def approach_allowance(distance: float, turn: float) -> float:
    """How long (s) an approach of ``distance`` m and ``turn`` rad may take."""
    return 2.0 * max(distance / V_MAX, abs(wrap(turn)) / W_MAX) + APPROACH_MARGIN_S


class SwitchRefused(TaskException):
    """The simulator would not switch (the real robot absent, lockstep with a robot on a
    wall clock, no fresh odometry, already tracking)."""

    robot: str
    real: str
    reason: str


class RealNotPresent(TaskException):
    """Nothing has come from the real robot for the presence timeout: no switch."""

    real: str
    silent_s: float


class RealNotReached(TaskException):
    """The real robot did not reach its start pose in time."""

    real: str
    error_m: float


_ODOMETRY: dict[int, dict[str, tuple[M.RealOdometry, float]]] = {}  # bus module id -> ...


def _latest(bus: Any) -> dict[str, tuple[M.RealOdometry, float]]:
    """The latest odometry of every real robot, and when it came (the bus clock), kept on
    this executive's bus module."""
    key = id(bus)
    if key not in _ODOMETRY:
        seen: dict[str, tuple[M.RealOdometry, float]] = {}
        bus.subscribe(
            M.RealOdometry, lambda m, env: seen.__setitem__(m.robot, (m, bus.clock.now()))
        )
        _ODOMETRY[key] = seen
    return _ODOMETRY[key]


def as_pose(transform: Pose | tuple[float, float, float] | TransformFit) -> Pose:
    if isinstance(transform, TransformFit):
        return transform.transform
    return transform if isinstance(transform, Pose) else Pose(*transform)


@goal
def bring_real_to(
    ctx,
    real: str,
    x: float,
    y: float,
    theta: float,
    transform: Pose | tuple[float, float, float] = (0.0, 0.0, 0.0),
    timeout: float = 0.0,
    drive: str = "omni",
):
    """Drive the real robot ``real`` to (x, y, theta) of the simulation's frame, seen
    through ``transform`` (its frame in the simulation's), on its own odometry. Returns
    the remaining error (m). ``timeout`` (s on the bus clock; 0: scaled to the way, once
    the robot is first heard: :func:`approach_allowance`). A ``"differential"`` base turns
    to face along its way, drives it and turns to the heading
    (:class:`behaviors.unicycle.Approach`)."""
    bus = ctx.executive.bus
    seen = _latest(bus)
    t = as_pose(transform)
    goal_pose = Pose(x, y, theta)
    deadline = ctx.now() + (timeout if timeout > 0 else APPROACH_START_S)
    scaled = timeout <= 0
    settled = 0
    err = math.inf
    started = ctx.now()
    approach = Approach(drive == "differential", GAIN, V_MAX, W_MAX, TOL_M, TOL_RAD, REDRIVE_M)
    while True:
        o, heard = seen.get(real, (None, -math.inf))
        if ctx.now() - max(heard, started) > PRESENCE_S:
            raise RealNotPresent(real, ctx.now() - heard if heard > -math.inf else math.inf)
        if o is not None and heard > -math.inf:
            here = t.compose(Pose(o.x, o.y, o.theta))
            d = here.relative(goal_pose)  # the goal in its body frame
            err = math.hypot(d.x, d.y)
            if scaled:  # the way is known now: the time it needs, and a margin
                deadline, scaled = ctx.now() + approach_allowance(err, d.theta), False
            twist = approach.twist(d)
            if twist is None:
                settled += 1
                bus.publish(M.RealTwist(real, 0.0, 0.0, 0.0), to=real)
                if settled >= 5:  # still there after the lag has played out
                    return err
            else:
                settled = 0
                bus.publish(M.RealTwist(real, *twist, ctx.now()), to=real)
        if ctx.now() > deadline:
            bus.publish(M.RealTwist(real, 0.0, 0.0, 0.0), to=real)
            raise RealNotReached(real, err)
        yield ctx.sleep(PERIOD)


# A differential base, turned to its heading in place, has drifted this far from the point
# it reached at most (its speed's noise while turning) before it drives there again.
REDRIVE_M = 3 * TOL_M


@goal
def switch_to_real(
    ctx,
    robot: str,
    real: str,
    transform: Pose | tuple[float, float, float] | TransformFit,
    max_age: float = 0.2,
    drive: str = "omni",
):
    """Play ``robot``'s role with the real robot ``real`` from now on: bring the real one
    to where the simulated one is, then switch. ``drive``: the real base's kinematics
    (``"differential"``: its approach and its controller keep to its heading). Returns the
    simulator's :class:`~simulator.messages.SwitchResult` (``jump_m``: how far the
    simulated robot moved at the switch).

    Raises:
        RealNotPresent: nothing came from the real robot for the presence timeout.
        SwitchRefused: the simulator refused (the reason says why).
        RealNotReached: the real robot did not get to the start pose.
    """
    t = as_pose(transform)
    state = yield ctx.query(M.WorldQuery(), to="simulator")
    here = M.robot_pose(state, robot)
    yield bring_real_to(real, here.x, here.y, here.theta, t, drive=drive)
    result = yield ctx.query(
        M.SwitchToReal(robot, real, t.x, t.y, t.theta, max_age, drive=drive), to="simulator"
    )
    if not result.ok:
        raise SwitchRefused(robot, real, result.reason)
    return result


@command
def switch_to_sim(ctx, robot: str):
    """``robot`` goes back to simulation, from where its real counterpart was."""
    result = yield ctx.query(M.SwitchToSim(robot), to="simulator")
    if not result.ok:
        raise SwitchRefused(robot, "", result.reason)
    return result


@goal
def fit_frame(
    ctx,
    real: str,
    points: list[tuple[float, float, float]],
    observe: str = "truth",
):
    """Estimate the transform from the real robot's frame to the simulation's: drive it to
    each of ``points`` (x, y, theta in its own frame; three or more, apart), and at each
    pair its odometry with where it is seen in the station. ``observe="truth"`` asks the
    stand-in (a real base has a motion-capture system there instead). Returns a
    :class:`~simulator.frames.TransformFit` (transform and residual)."""
    if len(points) < 3:
        raise ValueError(f"fit_frame: at least 3 points, got {len(points)}")
    seen = _latest(ctx.executive.bus)
    mine, station = [], []
    for x, y, theta in points:
        yield bring_real_to(real, x, y, theta)  # its own frame: the identity
        yield ctx.sleep(0.1)
        o = seen[real][0]
        mine.append(Pose(o.x, o.y, o.theta))
        if observe != "truth":
            raise ValueError(f"fit_frame: unknown observation source {observe!r}")
        t = yield ctx.query(M.TruthQuery(), to=real)
        station.append(Pose(t.x, t.y, t.theta))
    return fit_transform(station, mine)


@dataclass
class RealRole:
    """A simulated robot's role played by a real one, from a named step of the assembly on
    (``from_step`` empty: from the start)."""

    real: str
    from_step: str = ""
    transform: Pose = field(default_factory=lambda: Pose(0.0, 0.0, 0.0))
    drive: str = "omni"  # the real base's kinematics: "differential" is planned for as such
    switched_at: float = -1.0  # s, the bus clock (< 0: not yet)
    jump_m: float = 0.0

    def report(self, origin: float = 0.0) -> dict[str, Any]:
        """For the run report (``origin``: the clock's reading when the run began)."""
        return {
            "real": self.real,
            "from_step": self.from_step or "(the start)",
            "switched_at_s": round(self.switched_at - origin, 3) if self.switched_at >= 0 else -1,
            "switch_jump_mm": round(self.jump_m * 1000, 6),
            "drive": self.drive,
        }


def parse_frame(text: str) -> tuple[float, float, float]:
    """``X,Y,DEG`` (``--real-frame``): m, m, degrees.

    Raises:
        ValueError: not three numbers.
    """
    try:
        x, y, deg = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--real-frame: expected X,Y,DEG, got {text!r}") from None
    return x, y, deg


def parse_roles(
    specs: list[str], from_step: str = "", frame: Pose | None = None, drive: str = "omni"
) -> dict:
    """``ROBOT=REAL`` or ``ROBOT=REAL@STEP`` strings (``syndicate demo --real``) as roles;
    ``from_step`` is the step of those that name none, ``drive`` their bases' kinematics.

    Raises:
        ValueError: a spec is not of that form, or names a robot or a real robot twice.
    """
    roles: dict[str, RealRole] = {}
    for spec in specs:
        robot, sep, rest = spec.partition("=")
        real, at, step = rest.partition("@")
        if not sep or not robot or not real or (at and not step):
            raise ValueError(
                f"--real: expected ROBOT=REAL or ROBOT=REAL@STEP "
                f"(rib-catcher-1=realbot-1), got {spec!r}"
            )
        if robot in roles:
            raise ValueError(f"--real: {robot} is given twice")
        if real in {r.real for r in roles.values()}:
            raise ValueError(f"--real: {real} plays two roles")
        roles[robot] = RealRole(real, step or from_step, frame or Pose(0.0, 0.0, 0.0), drive)
    return roles


@goal
def switch_due(ctx, roles: dict, step: str, robots: list[str]):
    """At the start of ``step`` (of ``robots``): switch each of them whose real role begins
    there (or, for ``step`` "", at the start). Does nothing for the others."""
    for robot in robots:
        role = roles.get(robot)
        if role is None or role.switched_at >= 0 or role.from_step != step:
            continue
        result = yield switch_to_real(robot, role.real, role.transform, drive=role.drive)
        role.switched_at, role.jump_m = ctx.now(), result.jump_m
