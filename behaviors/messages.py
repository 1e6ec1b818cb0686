"""The behavioral layer's messages, in one place.

Executive -> behaviors (a query; the reply comes when the behavior ends, a
delayed response): :class:`BehaviorRequest` -> :class:`BehaviorResult`.
Behaviors -> controller (to one robot's controller): :class:`Goal`.
Controller -> everyone: :class:`GoalStatus`.
What a motion task returns to its caller: :class:`Motion` (where the robot
ended), :class:`Contact` (where it touched); both cross agents as messages.

Units: m, rad, s. Times are on the bus clock (simulated time in lockstep).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated

import ipc
from simulator.geometry import Pose

# How a goal's failure reason begins when the real robot it drove was lost.
REAL_LOST = "real robot lost:"


@ipc.message("ctl.Goal")
class Goal:
    """A motion for one robot's controller.

    ``mode``: ``line`` (by dx, dy, heading held), ``rotate`` (in place by
    ``angle``), ``rotate_about`` (about (px, py) by ``angle``), ``pose``
    (finalization: straight to (x, y, theta)), ``stop``.
    ``vmax``/``amax``: the profile's limits (m/s or rad/s; 0: the robot's own).
    ``start_time``: when the plan starts on the bus clock (< 0: at once);
    group members get the same one. ``track``: ``plan`` (follow the profile
    exactly) or ``velocity`` (the paper's curved-motion mode: constant rate,
    the angle to go watched for a jump across the goal).
    """

    id: int
    robot: str
    mode: str
    dx: ipc.Finite = 0.0
    dy: ipc.Finite = 0.0
    angle: ipc.Finite = 0.0
    px: ipc.Finite = 0.0
    py: ipc.Finite = 0.0
    x: ipc.Finite = 0.0
    y: ipc.Finite = 0.0
    theta: ipc.Finite = 0.0
    vmax: Annotated[float, ipc.Range(0.0)] = 0.0
    amax: Annotated[float, ipc.Range(0.0)] = 0.0
    start_time: ipc.Finite = -1.0
    track: str = "plan"
    stamp: float = 0.0
    group: str = ""  # a group primitive's members (comma-separated): they keep pace


@ipc.message("ctl.GoalStatus")
class GoalStatus:
    """``state``: active | succeeded | failed | preempted. Errors: distance and heading
    from the goal when it ended; ``jumped``: a curved motion jumped across its goal and
    was finalized."""

    id: int
    robot: str
    state: str
    error_m: float = 0.0
    error_rad: float = 0.0
    jumped: bool = False
    reason: str = ""
    time: float = 0.0
    x: float = 0.0  # where the robot was when the goal ended (m, rad; world frame)
    y: float = 0.0
    theta: float = 0.0
    # "active": when its plan is due to end (bus clock, s; -1: it has no plan). Sent again
    # when the plan is re-timed (after a hold or a stall), for timeouts scaled to it.
    ends_at: float = -1.0


@ipc.message("ctl.GroupProgress")
class GroupProgress:
    """How far along the group's plan a member driving a real robot really is (s of plan
    time, from its measured pose), so that the others do not run ahead of it."""

    group: str  # the members and the start time: one key per group motion
    robot: str
    progress: float  # s of plan time
    time: float  # the bus clock when measured


@ipc.message("ctl.StatsQuery")
class ControllerStatsQuery:
    pass


@ipc.message("ctl.Stats")
class ControllerStats:
    """How old the poses were when they reached the controller's handler (wall ms, from
    the stamp the simulator gave them), and, of that, how long they waited in the
    controller's process (from their arrival off its socket). The ``tail_*`` fields split
    the poses at or past the 99th percentile of age into where their time went (means, ms):
    from the stamp to the sending in the simulator, from the sending to the arrival off this
    controller's socket (central and the two hops), and in this process."""

    robot: str
    samples: int
    pose_age_ms_p50: float
    pose_age_ms_p99: float
    pose_age_ms_max: float
    pose_wait_ms_p99: float = 0.0
    tail_sender_ms: float = 0.0
    tail_bus_ms: float = 0.0
    tail_controller_ms: float = 0.0
    # Faults met: messages dropped for a field outside its declared type or range (by
    # sender), goals refused (an unknown mode, a value not finite), plans re-timed after a
    # hold or a stall, twists scaled back onto the kind's limits.
    dropped_by_sender: dict[str, int] = dataclasses.field(default_factory=dict)
    goals_refused: int = 0
    retimed: int = 0
    saturated: int = 0


@ipc.message("beh.Request")
class BehaviorRequest:
    """Run a behavior block on ``robot``: ``move_to`` (x, y, theta), ``translate`` (dx, dy),
    ``rotate`` (angle), ``rotate_about`` (px, py, angle), ``follow`` (a group member's share:
    a Goal's fields), ``move_until_contact`` (dx, dy; ``part``, ``sensor``), ``grab``
    (``part``), ``release`` (``part``), ``lift`` (up), ``hold`` (seconds), ``stop``."""

    robot: str
    behavior: str
    args: dict[str, float]
    part: str = ""
    text: dict[str, str] | None = None
    # s on the bus clock; 0 for a motion: scaled to it (behaviors.blocks.scaled_deadline)
    timeout: float = 0.0


@ipc.message("beh.Result")
class BehaviorResult:
    ok: bool
    robot: str
    behavior: str
    reason: str = ""
    error_m: float = 0.0
    error_rad: float = 0.0
    jumped: bool = False
    part: str = ""
    contact_x: float = 0.0  # where a contact happened, for move_until_contact (m)
    contact_y: float = 0.0
    elapsed: float = 0.0
    end_x: float = 0.0  # a motion's: where the robot was when it ended (m, rad)
    end_y: float = 0.0
    end_theta: float = 0.0


@ipc.message("beh.Motion")
class Motion:
    """What a motion task (``move_to``, ``translate``, ``rotate``, ``rotate_about``)
    returns: where the robot ended (world frame: m, rad) and how far that is from the goal."""

    robot: str
    behavior: str
    x: float
    y: float
    theta: float
    error_m: float = 0.0  # from the goal, when it ended
    error_rad: float = 0.0
    jumped: bool = False  # a curved motion jumped across its goal and was finalized
    elapsed: float = 0.0  # s on the bus clock

    @property
    def pose(self) -> Pose:
        """Where the robot ended."""
        return Pose(self.x, self.y, self.theta)


@ipc.message("beh.Contact")
class Contact:
    """What ``move_until_contact`` returns: the part touched and where (world frame, m)."""

    robot: str
    part: str
    x: float
    y: float
    elapsed: float = 0.0
