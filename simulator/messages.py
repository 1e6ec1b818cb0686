"""The simulator's messages on the bus, in one place.

Published once when the run starts: :class:`Layout` (what is in the world,
for viewers and recordings). Published each step: :class:`Poses` (every
robot's pose; subscribe with queue length 1), :class:`OwnPose` (each robot's own, to
its controller alone) and, in lockstep, ``ipc.ClockTick``. Published on change:
:class:`WorldState` (as ``sim.WorldChanged``), :class:`CollisionEvent`,
:class:`ContactEvent`. Received: :class:`VelocityCommand` (a robot's body
twist, held until the next). Queries: :class:`GrabRequest` ->
:class:`GrabResult`, :class:`ReleaseRequest` -> :class:`ReleaseResult`,
:class:`LiftRequest` -> :class:`LiftResult`, :class:`WorldQuery` ->
:class:`WorldState`, :class:`AllowContact` -> :class:`Ack`,
:class:`StopRequest` -> :class:`Ack`. Start-up: a simulator told to wait for components asks each
(:class:`ReadyCheck`, a query) until it answers :class:`Ready`; a component
answers once it is set up (:func:`answer_ready`).

Units: m, rad, s; ``stamp`` fields are wall-clock send times (epoch seconds).
"""

from __future__ import annotations

import dataclasses

import ipc
from simulator.geometry import Pose


@ipc.message("sim.RobotPose")
class RobotPose:
    """``held``: the simulator holds it still (its command went stale, or a member of its
    group's did, or the bus was lost): its controller re-times its plan from here.
    ``released``: when its last hold ended, on the bus clock (-1: never held), the same
    moment for a whole group, from which the re-timed plans begin."""

    name: str
    x: ipc.Finite
    y: ipc.Finite
    theta: ipc.Finite
    held: bool = False
    released: float = -1.0


@ipc.message("sim.Poses", hold=False)
class Poses:
    """Every robot's pose at simulated ``time`` (the state at the start of ``step``)."""

    time: float
    step: int
    robots: list[RobotPose]
    stamp: float = 0.0


@ipc.message("sim.OwnPose", hold=False)
class OwnPose:
    """One robot's entry of the step's :class:`Poses`, sent to that robot's controller
    alone (``to="<robot>.controller"``): all a controller reads of the poses. Each of N
    controllers decoding the whole fleet's cost the square of the fleet a step (76 us a
    controller at 70 robots: 5.3 ms a step)."""

    time: float
    step: int
    robot: RobotPose
    stamp: float = 0.0


@ipc.message("sim.Velocity", hold=False)
class VelocityCommand:
    """A body twist for one robot (m/s, m/s, rad/s), computed from the poses of ``step``."""

    robot: str
    vx: ipc.Finite
    vy: ipc.Finite
    omega: ipc.Finite
    step: int = -1
    stamp: float = 0.0


@ipc.message("sim.RobotState")
class RobotState:
    name: str
    kind: str
    x: float
    y: float
    theta: float
    lift_up: bool
    holding: list[str]


@ipc.message("sim.PartState")
class PartState:
    name: str
    kind: str
    x: float
    y: float
    theta: float
    holders: list[str]
    disagreement: float  # m, now: the spread of the poses its holders imply


@ipc.message("sim.WorldState")
class WorldState:
    time: float
    step: int
    robots: list[RobotState]
    parts: list[PartState]
    max_disagreement: float = 0.0  # m, over the run so far
    collisions: int = 0  # unintended contacts so far
    max_formation_deviation: float = 0.0  # m: largest change of holders' pairwise distances
    # What the simulator's guard did to the commands (simulator.guard): scaled back onto
    # the limits, refused (by sender, ``name: count``), robots stopped for stale commands,
    # and the largest command received over its kind's limits (1.0: on them).
    commands_clamped: int = 0
    commands_refused: dict[str, int] = dataclasses.field(default_factory=dict)
    stale_stops: int = 0
    max_command_over_limit: float = 0.0
    # Sideways parts of commands a differential base's kind cannot do, dropped.
    lateral_dropped: int = 0


def part_pose(state: WorldState, name: str) -> Pose:
    """Where a part is, from a world state (the simulator's, or a real system's sensing)."""
    p = next((p for p in state.parts if p.name == name), None)
    if p is None:
        raise KeyError(f"no part {name!r} in the world")
    return Pose(p.x, p.y, p.theta)


def robot_pose(state: WorldState, name: str) -> Pose:
    r = next((r for r in state.robots if r.name == name), None)
    if r is None:
        raise KeyError(f"no robot {name!r} in the world")
    return Pose(r.x, r.y, r.theta)


@ipc.message("sim.PartShape")
class PartShape:
    name: str
    kind: str
    outlines: list[list[tuple[float, float]]]  # m, in the part's frame: one per shape


@ipc.message("sim.RobotShape")
class RobotShape:
    """A robot and its kind's outlines, in the robot's frame (m)."""

    name: str
    kind: str
    footprint: list[list[tuple[float, float]]]  # the base: one outline per shape
    tool: list[tuple[float, float]]  # where it grips
    arm: list[list[tuple[float, float]]]  # the catcher's arm, if any


@ipc.message("sim.Layout")
class Layout:
    """What is in the world (published once, when the run starts): enough for a viewer
    or a recording to draw it (with the leader's ``syn.Floor`` for the regions)."""

    robots: list[RobotShape]
    parts: list[PartShape]
    state: WorldState


@ipc.message("sim.WorldChanged")
class WorldChanged:
    state: WorldState
    why: str


@ipc.message("sim.WorldQuery")
class WorldQuery:
    pass


@ipc.message("sim.Grab")
class GrabRequest:
    robot: str
    part: str = ""  # empty: any part under the tool
    # A group grab: these robots take the same part in the same instant (all or none), so
    # that none of them touches it as another's held part in between.
    together: list[str] | None = None


@ipc.message("sim.GrabResult")
class GrabResult:
    ok: bool
    robot: str
    part: str
    reason: str = ""


@ipc.message("sim.Release")
class ReleaseRequest:
    robot: str
    part: str = ""  # empty: everything it holds


@ipc.message("sim.ReleaseResult")
class ReleaseResult:
    robot: str
    released: list[str]


@ipc.message("sim.Lift")
class LiftRequest:
    robot: str
    up: bool


@ipc.message("sim.LiftResult")
class LiftResult:
    ok: bool
    reason: str = ""


@ipc.message("sim.AllowContact")
class AllowContact:
    a: str
    b: str
    allowed: bool = True


@ipc.message("sim.Stop")
class StopRequest:
    pass


@ipc.message("sim.Ack")
class Ack:
    ok: bool = True


@ipc.message("sim.Collision")
class CollisionEvent:
    a: str
    b: str
    x: float
    y: float
    time: float


@ipc.message("sim.Contact")
class ContactEvent:
    robot: str  # the sensor's robot
    part: str
    x: float
    y: float
    touching: bool
    time: float


@ipc.message("sim.ReadyCheck")
class ReadyCheck:
    """Asked of each component by a simulator about to start; answered with :class:`Ready`."""


@ipc.message("sim.Ready")
class Ready:
    name: str


def answer_ready(bus: ipc.Module) -> None:
    """Make ``bus`` answer the simulator's ready check (call it once set up)."""
    bus.subscribe(ReadyCheck, lambda q, env: Ready(bus.name))


# ------------------------------------------------------------------- real robots
# What a real base's driver takes and gives on the bus (the same whatever carries it to
# the base: a driver that is a bus module, or the ROS 2 bridge). Its poses are in its own
# frame and its stamps on its own clock: relating them to the simulation's is the switch's
# work (syndicate.hybrid).


@ipc.message("real.Twist")
class RealTwist:
    """A body twist for a real base (m/s, m/s, rad/s), held until the next or its
    watchdog."""

    robot: str
    vx: ipc.Finite
    vy: ipc.Finite
    omega: ipc.Finite
    stamp: float = 0.0  # the bus clock when sent (s)


@ipc.message("real.Odometry")
class RealOdometry:
    """A real base's pose in its own frame (m, rad) and body twist, at ``stamp`` on its own
    clock (s)."""

    robot: str
    x: ipc.Finite
    y: ipc.Finite
    theta: ipc.Finite
    vx: ipc.Finite
    vy: ipc.Finite
    omega: ipc.Finite
    stamp: ipc.Finite


@ipc.message("real.Tool")
class RealTool:
    """A tool command for a real base that has one: ``tool`` is ``lift`` (``on``: up) or
    ``gripper`` (``on``: closed). Sent when the simulated robot it plays lifts or grabs."""

    robot: str
    tool: str
    on: bool


@ipc.message("real.Heartbeat")
class RealHeartbeat:
    robot: str
    stamp: float  # its own clock (s)
    status: str = "ok"  # "ok", or what is wrong ("watchdog": stopped for want of commands)
    # "wall": it runs on its own wall clock, as hardware does; "bus": a stand-in stepped on
    # the bus clock in lockstep (the only kind of real robot lockstep can wait for).
    clock: str = "wall"


@ipc.message("real.TimeProbe")
class TimeProbe:
    """Asked of a real base's driver: answered at once with its clock's reading."""

    sent: float  # the asker's clock when sent (s)


@ipc.message("real.TimeReply")
class TimeReply:
    sent: float
    remote: float  # the base's own clock when it answered (s)


@ipc.message("real.TruthQuery")
class TruthQuery:
    """Asked of a stand-in only (a real base has no such thing): where it truly is."""


@ipc.message("real.Truth")
class Truth:
    x: float  # m, the station's frame
    y: float
    theta: float
    time: float  # s, true time since it started
    watchdog_stops: int
    commands: int
    stamp: float = 0.0  # the wall clock (epoch s) when it was taken
    lift_up: bool = True
    gripping: bool = False


# ------------------------------------------------------------ the real/sim switch


@ipc.message("sim.SwitchToReal")
class SwitchToReal:
    """From now on ``robot`` tracks the real robot ``real``: its pose is
    ``transform.compose(real's odometry)`` (the transform from the real robot's frame to
    the simulation's), and the twists commanded to it go to the real robot. Refused while
    the real robot is not present, or in lockstep with one on a wall clock."""

    robot: str
    real: str
    x: float  # the transform: m, m, rad
    y: float
    theta: float
    max_age_s: float = 0.2  # an odometry older than this (bus clock) is not used
    lag_s: float = 0.05  # its velocity's response time, which its controller anticipates
    # Its kinematics (simulator.model.DRIVES): a "differential" one is driven along its
    # heading, and its controller refuses a plan it cannot follow (behaviors.controller).
    drive: str = "omni"


@ipc.message("sim.SwitchToSim")
class SwitchToSim:
    """``robot`` goes back to integrating its commanded twist, from where it is."""

    robot: str


@ipc.message("sim.SwitchResult")
class SwitchResult:
    ok: bool
    robot: str
    real: str = ""
    reason: str = ""
    jump_m: float = 0.0  # how far its pose moved at the switch
    jump_rad: float = 0.0


@ipc.message("sim.Switched")
class Switched:
    """``robot`` now tracks the real robot ``real`` (``tracking``), or is simulated again:
    its controller closes its loop accordingly (behaviors.controller)."""

    robot: str
    real: str
    tracking: bool
    lag_s: float = 0.0  # the real robot's velocity response time (s)
    drive: str = "omni"  # the real robot's kinematics (SwitchToReal.drive)


@ipc.message("sim.RealLost")
class RealLost:
    """The real robot a simulated one tracks stopped reporting (no heartbeat for the
    presence timeout): it is stopped and its controller stops commanding it."""

    robot: str
    real: str
    time: float
    silent_s: float  # how long nothing had come from it


@ipc.message("sim.TrackingQuery")
class TrackingQuery:
    robot: str


@ipc.message("sim.Tracking")
class TrackingState:
    """What the simulator knows of a tracked robot's real counterpart."""

    robot: str
    real: str  # "" when it is not tracking one
    odometry_age_s: float  # bus clock, by the clock fit
    stale: int  # steps its pose was held for want of a fresh odometry
    clock_offset_s: float  # the real clock = offset + rate * bus clock
    clock_rate: float
    clock_sd_s: float
    probes: int
