"""Every behavior and motion primitive as a TDL command (or goal), for task trees.

Spawn them like any task, locally or on a robot's agent (``on=``)::

    yield move_to("spar-carrier-1", 2.0, 1.0, 0.0)
    yield group_rotate(["spar-carrier-1", "spar-carrier-2"], px=1.0, py=1.0, angle=math.pi / 2)

A command asks the robot's behavioral process (``<robot>.behaviors``) and
completes when the behavior ends; a failure raises :class:`BehaviorFailed`
(a task exception, for handlers) with the behavior's reason. The executive
must run on a bus module.

A motion's ``timeout`` (s on the bus clock) is 0 by default: scaled to the motion, its
planned duration (after any hold or stall) plus half that plus 10 s, so a long carry on a
large floor does not time out and a stuck one does not wait long. Pass a positive one to
bound it yourself.

Group primitives compute one motion profile for all members from every
member's limits (for a rotation about p: omega at most each member's max turn
rate and with V_max >= omega * r), pick one start time a little ahead on the
bus clock, and give each member its share; the members start together and
stay rigid throughout.
"""

from __future__ import annotations

import math
from typing import Any

from behaviors.messages import REAL_LOST, BehaviorRequest, BehaviorResult, Contact, Motion
from behaviors.plans import (
    Profile,
    differential_trouble,
    pole,
    rotation_limits,
    translation_limits,
)
from simulator.geometry import Pose
from simulator.messages import GrabRequest, GrabResult, WorldQuery, WorldState
from simulator.model import RobotKind, load_kinds
from tdl import TaskException, command, goal

GROUP_LEAD_S = 0.1  # the group starts this long after its plan is made (bus clock)
# A motion's timeout is its block's, scaled to the motion; the bus query's wall-clock net
# under it only catches a behavioral process that never answers.
SCALED_NET_S = 3600.0
_KINDS: dict[str, RobotKind] = {}


class BehaviorFailed(TaskException):
    """A behavior block ended without success."""

    robot: str
    behavior: str
    reason: str
    timeout: bool = False


class GroupInfeasible(TaskException):
    """A member cannot take its share of a group motion: a differential base (its kind's
    ``drive``) asked to move sideways of its heading, or to rotate about a point off its
    axle line. Raised before any member is started."""

    robot: str
    reason: str


class RealRobotLost(BehaviorFailed):
    """The real robot this one tracks stopped reporting (the real/sim switch): it was
    stopped. A handler may switch it back to simulation and go on."""

    real: str = ""


def _kinds() -> dict[str, RobotKind]:
    if not _KINDS:
        _KINDS.update(load_kinds())
    return _KINDS


def _behave(
    ctx: Any,
    robot: str,
    behavior: str,
    args: dict[str, float] | None = None,
    part: str = "",
    text: dict[str, str] | None = None,
    timeout: float = 0.0,
):
    """Run one behavior block and return its result (a generator: ``yield from``);
    ``timeout`` in s on the bus clock, 0 for a motion: scaled to it (its plan's duration,
    plus slack and a margin: :func:`behaviors.blocks.scaled_deadline`)."""
    req = BehaviorRequest(
        robot, behavior, {k: float(v) for k, v in (args or {}).items()}, part, text, timeout
    )
    # The bus query's own timeout is wall time and only a safety net: the block
    # times out on the bus clock, which may run faster or slower than the wall.
    net = max(120.0, 4 * timeout) if timeout > 0 else SCALED_NET_S
    reply: BehaviorResult = yield ctx.query(req, to=f"{robot}.behaviors", timeout=net)
    if not reply.ok:
        if reply.reason.startswith(REAL_LOST):
            real = reply.reason[len(REAL_LOST) :].split(":")[0].strip()
            raise RealRobotLost(robot, behavior, reply.reason, False, real)
        raise BehaviorFailed(robot, behavior, reply.reason, reply.reason.startswith("timed out"))
    return reply


def _motion(reply: BehaviorResult) -> Motion:
    """A motion block's answer as what the task returns: where the robot ended."""
    return Motion(
        reply.robot,
        reply.behavior,
        reply.end_x,
        reply.end_y,
        reply.end_theta,
        reply.error_m,
        reply.error_rad,
        reply.jumped,
        reply.elapsed,
    )


def heading(theta: float, name: str = "theta") -> float:
    """A heading in radians, checked: the API's angles are radians (the world files' are
    degrees, in fields named ``_deg``), so a heading beyond a full turn is a unit slip.

    Raises:
        ValueError: ``|theta|`` is more than 2 pi (naming the argument and the fix).
    """
    if not math.isfinite(theta) or abs(theta) > math.tau + 1e-9:
        raise ValueError(
            f"{name}={theta!r}: headings are in radians, within one turn (|{name}| <= 2 pi); "
            f"if {theta!r} is in degrees, pass math.radians({theta!r})"
        )
    return theta


@command
def behave(
    ctx,
    robot: str,
    behavior: str,
    args: dict[str, float] | None = None,
    part: str = "",
    text: dict[str, str] | None = None,
    timeout: float = 0.0,
):
    """Any behaviour of :mod:`behaviors.registry` by its name, a user's own among them:
    its numbers (``args``), part and texts as its entry reads them; ``timeout`` 0 for a
    motion scales to it. Returns the :class:`~behaviors.messages.BehaviorResult`; a
    failure raises :class:`BehaviorFailed`."""
    return (yield from _behave(ctx, robot, behavior, args, part, text, timeout))


@command
def move_to(ctx, robot: str, x: float, y: float, theta: float, timeout: float = 0.0):
    """Straight to (x, y) m with the heading held, then turn in place to the heading
    ``theta`` (rad, world frame); returns the :class:`~behaviors.messages.Motion`: where the
    robot ended. Raises ValueError for a heading beyond a full turn (degrees, by mistake)."""
    args = {"x": x, "y": y, "theta": heading(theta)}
    return _motion((yield from _behave(ctx, robot, "move_to", args, timeout=timeout)))


@command
def translate(ctx, robot: str, dx: float, dy: float, timeout: float = 0.0):
    """A straight line by (dx, dy) m in the world frame, heading held; returns the
    :class:`~behaviors.messages.Motion`."""
    reply = yield from _behave(ctx, robot, "translate", {"dx": dx, "dy": dy}, timeout=timeout)
    return _motion(reply)


@command
def rotate(ctx, robot: str, angle: float, timeout: float = 0.0):
    """Rotation in place by ``angle`` rad (counter-clockwise positive; more than a turn is
    allowed); returns the :class:`~behaviors.messages.Motion`."""
    return _motion((yield from _behave(ctx, robot, "rotate", {"angle": angle}, timeout=timeout)))


@command
def rotate_about(
    ctx, robot: str, px: float, py: float, angle: float, track: str = "plan", timeout: float = 0.0
):
    """Rotation about the point (px, py) m by ``angle`` rad (``track="velocity"``: the
    paper's constant-rate mode with jump detection); returns the
    :class:`~behaviors.messages.Motion`."""
    reply = yield from _behave(
        ctx,
        robot,
        "rotate_about",
        {"px": px, "py": py, "angle": angle},
        text={"track": track},
        timeout=timeout,
    )
    return _motion(reply)


@command
def move_until_contact(
    ctx,
    robot: str,
    dx: float,
    dy: float,
    part: str = "",
    sensor: str = "",
    speed: float = 0.0,
    timeout: float = 0.0,
):
    """Move by at most (dx, dy) m until ``sensor``'s contact sensor (default: the robot's)
    touches ``part`` (default: any); returns the :class:`~behaviors.messages.Contact`:
    the part touched and where. Fails (BehaviorFailed) if nothing is met on the way."""
    reply = yield from _behave(
        ctx,
        robot,
        "move_until_contact",
        {"dx": dx, "dy": dy, "speed": speed},
        part,
        {"sensor": sensor or robot},
        timeout,
    )
    return Contact(reply.robot, reply.part, reply.contact_x, reply.contact_y, reply.elapsed)


@command
def grab(ctx, robot: str, part: str = "", timeout: float = 10.0):
    """Pick up ``part`` (or any part) under the robot's tool."""
    return (yield from _behave(ctx, robot, "grab", part=part, timeout=timeout))


@command
def group_grab(ctx, robots: list[str], part: str):
    """Several robots take one part in the same instant (all or none).

    Grabbing one after the other would leave the later ones' tools touching a part
    that is already held (a collision, in realtime, between two grabs).
    """
    reply: GrabResult = yield ctx.query(
        GrabRequest(robots[0], part, list(robots[1:])), to="simulator"
    )
    if not reply.ok:
        raise BehaviorFailed(reply.robot, "group_grab", reply.reason)
    return reply


@command
def release(ctx, robot: str, part: str = "", timeout: float = 10.0):
    return (yield from _behave(ctx, robot, "release", part=part, timeout=timeout))


@command
def lift(ctx, robot: str, up: bool, timeout: float = 10.0):
    """Raise (``up``) or lower the robot's lift; lowering sets down what it holds."""
    return (yield from _behave(ctx, robot, "lift", {"up": 1.0 if up else 0.0}, timeout=timeout))


@command
def hold(ctx, robot: str, seconds: float):
    """Stay put for ``seconds`` (bus clock)."""
    return (yield from _behave(ctx, robot, "hold", {"seconds": seconds}, timeout=seconds + 10.0))


@command
def follow(
    ctx,
    robot: str,
    mode: str,
    args: dict[str, float],
    timeout: float = 0.0,
    group: list[str] | None = None,
):
    """A group member's share of a group primitive (a shared profile and start time;
    ``group``: the members, so that they keep pace with the slowest)."""
    text = {"mode": mode, "group": ",".join(group or [])}
    return (yield from _behave(ctx, robot, "follow", args, text=text, timeout=timeout))


# ------------------------------------------------------------- groups


def _members(state: WorldState, robots: list[str]) -> list[tuple[Pose, RobotKind]]:
    by_name = {r.name: r for r in state.robots}
    missing = [r for r in robots if r not in by_name]
    if missing:
        raise ValueError(f"no robots {missing} in the world")
    kinds = _kinds()
    return [
        (Pose(by_name[r].x, by_name[r].y, by_name[r].theta), kinds[by_name[r].kind]) for r in robots
    ]


def _feasible(
    robots: list[str],
    members: list[tuple[Pose, RobotKind]],
    line: tuple[float, float] | None = None,
    about: tuple[float, float] | None = None,
) -> None:
    """Raise :class:`GroupInfeasible` for the first differential member that cannot follow
    a translation by ``line`` or a rotation ``about`` a point."""
    for name, (p, k) in zip(robots, members, strict=True):
        why = differential_trouble(p, line, about) if k.drive == "differential" else ""
        if why:
            raise GroupInfeasible(name, f"{name} is a differential base: the group's {why}")


@goal
def group_translate(ctx, robots: list[str], dx: float, dy: float, timeout: float = 0.0):
    """Every member moves by (dx, dy) with the same velocity profile, starting together.
    Raises :class:`GroupInfeasible` if a differential member cannot."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    members = _members(state, robots)
    _feasible(robots, members, line=(dx, dy))
    v, a = translation_limits([(k.max_speed, k.max_accel) for _, k in members])
    start = ctx.now() + GROUP_LEAD_S
    for r in robots:
        ctx.spawn(
            follow(
                r,
                "line",
                {"dx": dx, "dy": dy, "vmax": v, "amax": a, "start_time": start},
                timeout,
                robots,
            )
        )
    return {"vmax": v, "amax": a, "duration": Profile(math.hypot(dx, dy), v, a).duration}


@goal
def group_rotate(ctx, robots: list[str], px: float, py: float, angle: float, timeout: float = 0.0):
    """Every member rotates about (px, py) by ``angle`` with one angular profile: omega is at
    most every member's max turn rate and V_max >= omega * r for each; likewise the
    acceleration. Raises :class:`GroupInfeasible` if a differential member cannot."""
    state = yield ctx.query(WorldQuery(), to="simulator")
    members = _members(state, robots)
    _feasible(robots, members, about=(px, py))
    w, a = rotation_limits(
        [
            (
                math.hypot(p.x - px, p.y - py),
                k.max_speed,
                k.max_accel,
                k.max_turn_rate,
                k.max_turn_accel,
            )
            for p, k in members
        ]
    )
    start = ctx.now() + GROUP_LEAD_S
    for r in robots:
        ctx.spawn(
            follow(
                r,
                "rotate_about",
                {"px": px, "py": py, "angle": angle, "vmax": w, "amax": a, "start_time": start},
                timeout,
                robots,
            )
        )
    return {"omega": w, "alpha": a, "duration": Profile(angle, w, a).duration}


@goal
def group_move(
    ctx,
    robots: list[str],
    initial: tuple[float, float, float],
    final: tuple[float, float, float],
    method: str = "pole",
    timeout: float = 0.0,
):
    """Move the group rigidly so that the frame ``initial`` (x, y, theta) goes to ``final``.

    ``method="pole"``: a single rotation about the displacement's pole (no
    translation); ``"centroid"``: rotation about the members' centroid, then a
    translation. Both reach the same end state.
    """
    if method not in ("pole", "centroid"):
        raise ValueError(f"group_move: method must be 'pole' or 'centroid', got {method!r}")
    a, b = Pose(*initial), Pose(*final)
    fixed = pole(a, b)
    if fixed is None:
        yield group_translate(robots, b.x - a.x, b.y - a.y, timeout)
        return "translation"
    px, py, angle = fixed
    if method == "pole":
        yield group_rotate(robots, px, py, angle, timeout)
        return "pole"
    state = yield ctx.query(WorldQuery(), to="simulator")
    members = _members(state, robots)
    cx = sum(p.x for p, _ in members) / len(members)
    cy = sum(p.y for p, _ in members) / len(members)
    yield group_rotate(robots, cx, cy, angle, timeout)
    # The centroid does not move in that rotation; the rest of the motion is a translation.
    moved = Pose(cx, cy, 0.0).rotated_about(px, py, angle)
    yield group_translate(robots, moved.x - cx, moved.y - cy, timeout)
    return "centroid"
