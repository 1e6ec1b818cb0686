"""The robot controller: velocity modes for an omnidirectional base, one per robot.

Each time the poses arrive (every control step), the controller computes the
body twist for its robot and sends it to the simulator (or a physical robot):

- following a plan (line, rotation in place, rotation about a point, and
  group members' shares): the twist that reaches the plan's next pose, which
  respects the plan's velocity and acceleration limits;
- finalization: straight to the goal, within the robot's limits;
- velocity tracking of a curved motion (``track="velocity"``): constant
  rate about the point, the angle to go watched; a jump across the goal
  (from (-90, 0) to (0, 90) degrees, the goal at 0) switches to finalization.

Goal status is published when a goal starts and ends. Run:
``python -m behaviors.layer --scenario FILE --robot NAME --part controller``.
"""

from __future__ import annotations

import heapq
import math
import time
from array import array

import ipc
from behaviors import messages as M
from behaviors import unicycle
from behaviors.messages import REAL_LOST
from behaviors.plans import (
    LinePlan,
    Plan,
    Profile,
    RotateAboutPlan,
    RotatePlan,
    differential_trouble,
)
from simulator.geometry import Pose, integrate, twist_to, wrap
from simulator.guard import SLACK, over_limit, speed_up_scale
from simulator.messages import OwnPose, RealLost, Switched, VelocityCommand
from simulator.model import RobotKind

DONE_M = 1e-4  # m: a goal is reached within this (in lockstep it lands exactly)
DONE_RAD = 1e-4
# Driving a real robot (the real/sim switch): its pose comes late (a transport delay, a
# pose stream at its own rate) and its velocity lags the command, so the one-step
# (deadbeat) correction that is exact for a simulated base would oscillate. It follows
# the plan's own velocity, and corrects toward the plan at this rate instead (1/s).
REAL_GAIN = 3.0
REAL_DONE_M = 2e-4
REAL_DONE_RAD = math.radians(0.01)
# In realtime a pose is some milliseconds old when it arrives (its stamp says how old), and
# the robot has gone on meanwhile with the twist in force: the controller steers from where
# that twist has taken it by now (a Smith predictor), so that a pose late by more for one
# member of a group than for another does not bend their formation. Older than this, the
# stamp is not trusted (another host's clock): the pose is taken as it is.
PREDICT_MAX_S = 0.1
# A gap of more than this many control periods between two poses is a stall (this process
# or the bus stood still): the plan is re-timed from where the robot is, from rest, rather
# than chased. The simulator's and a driver's watchdogs stop a robot after as long.
STALL_PERIODS = 3
# A plan's end is said again once it moves by more than this (s): often enough for a
# timeout scaled to the motion, rarely enough to cost nothing while a hold lasts.
ANNOUNCE_S = 1.0
# A member keeping pace with a real one moves its plan time toward the real one's
# reported progress by this fraction of the gap each control period (a first-order filter,
# 0.4 s at 50 Hz): the progress, measured from a real pose, jitters, and chasing each
# jitter at once asks for speed-ups the kind's accelerations cut short while its slow-downs
# are not, so the member fell ever behind (25 mm of bend in the hybrid demo; 3.4 mm so).
PACE_GAIN = 0.05
# A differential-drive real base (behaviors.unicycle) cannot take out an error sideways
# standing: a plan's end is reached with one up to this (m), which its next line takes
# out as it drives; beyond it, it approaches the goal (turn, drive, turn) to finish.
LATERAL_DONE_M = 1e-3
APPROACH_GAIN, APPROACH_V, APPROACH_W = 1.5, 0.05, 0.3  # 1/s, m/s, rad/s
MODES = ("line", "rotate", "rotate_about", "pose", "stop")
TRACKS = ("plan", "velocity")
# The goal's fields that are numbers: each must be finite, the limits not negative.
_NUMBERS = ("dx", "dy", "angle", "px", "py", "x", "y", "theta", "vmax", "amax", "start_time")


def _capped(asked: float, limit: float) -> float:
    """A goal's limit (0: none) within the kind's."""
    return min(asked, limit) if asked > 0 else limit


class Controller:
    """Drives one robot.

    Args:
        bus: its module (give it ``SimClock(OwnPose, on_demand=True)`` in lockstep). It
            takes the poses only while it has a goal: an idle controller is not woken.
        robot: the robot's name.
        kind: its kind (limits).
        step: the control period (s): one lockstep step.
    """

    def __init__(self, bus: ipc.Module, robot: str, kind: RobotKind, step: float) -> None:
        self.bus, self.robot, self.kind, self.step = bus, robot, kind, step
        self.goal: M.Goal | None = None
        self.plan: Plan | None = None
        self.start: Pose | None = None
        self.here: Pose | None = None  # the robot's latest pose (for a goal's end status)
        self.start_time = 0.0
        self.announced_end = -1.0  # the plan's end as last said in an "active" status
        self.finalizing = False
        self.jumped = False
        self.prev_togo: float | None = None
        self.moving = False
        self.twist = (0.0, 0.0, 0.0)  # the last twist sent: the one in force
        self.last_tick: float | None = None  # the bus time of the last pose handled
        self.sent_at = -math.inf  # the bus time the twist in force was sent
        self.waiting = False  # held still by the simulator: the plan re-timed, not begun
        self.retimed = 0  # how often a plan was re-timed after a hold or a stall
        self.saturated = 0  # twists scaled back onto the kind's limits here
        self.refused = 0  # goals refused (an unknown mode, a value not finite)
        # Realtime (the wall clock): steer from the pose predicted for now. In lockstep a
        # pose is of the very step its twist is for: nothing to predict.
        self.predict = not getattr(bus.clock, "simulated", False)
        # Each pose's age on arrival at the handler, and of it the part before its sender
        # sent it and the part spent in this process (wall s), one per step for the whole
        # run: as arrays of doubles, 24 bytes a step, where a list of tuples took 144 (the
        # default world's 20,000 steps grew each controller by 2.9 MB).
        self.pose_ages = array("d")
        self.pose_sender = array("d")
        self.pose_waits = array("d")
        self.listening = False
        self.real = ""  # the real robot its twists drive, if any (the real/sim switch)
        # The kinematics of the base its twists drive: its kind's, or the real robot's it
        # tracks. A differential one is given no sideways speed, nor a plan needing one.
        self.drive = kind.drive
        self.approach: unicycle.Approach | None = None  # finishing a differential base's goal
        self.lead = 0.0  # s: how far ahead its feedforward looks, for the real robot's lag
        # A group motion: the slowest member's progress, as last reported (plan s, time).
        self.group_key = ""
        self.slowest: dict[str, tuple[float, float]] = {}
        self.paced: float | None = None  # the plan time a member keeping pace aims for
        bus.subscribe(M.Goal, self._on_goal)
        bus.subscribe(Switched, self._on_switched)
        bus.subscribe(M.GroupProgress, self._on_group_progress)
        bus.subscribe(M.ControllerStatsQuery, lambda q, e: self.stats())
        bus.subscribe(RealLost, self._on_real_lost)

    def stats(self) -> M.ControllerStats:
        """Pose-age statistics: how stale poses were on arrival here (wall ms)."""
        faults = {
            "dropped_by_sender": self.bus.refused_by_sender,
            "goals_refused": self.refused,
            "retimed": self.retimed,
            "saturated": self.saturated,
        }
        n = len(self.pose_ages)
        if not n:
            return M.ControllerStats(self.robot, 0, 0.0, 0.0, 0.0, **faults)
        ages = sorted(a * 1000 for a in self.pose_ages)
        p99 = min(n - 1, int(0.99 * n))
        # The wait's 99th percentile: the smallest of the n - p99 largest (no full sort).
        wait_p99 = heapq.nlargest(n - p99, self.pose_waits)[-1] * 1000
        # The tail, split: the poses at or past the 99th percentile, their three parts.
        samples = zip(self.pose_ages, self.pose_sender, self.pose_waits, strict=True)
        tail = [(s, a - s - w, w) for a, s, w in samples if a * 1000 >= ages[p99]]
        ms = 1000 / len(tail)
        return M.ControllerStats(
            self.robot,
            n,
            ages[n // 2],
            ages[p99],
            ages[-1],
            wait_p99,
            tail_sender_ms=sum(t[0] for t in tail) * ms,
            tail_bus_ms=sum(t[1] for t in tail) * ms,
            tail_controller_ms=sum(t[2] for t in tail) * ms,
            **faults,
        )

    # --------------------------------------------------------------- goals

    def _on_goal(self, goal: M.Goal, env: ipc.Envelope) -> None:
        if goal.robot != self.robot:
            return
        why = self._invalid(goal)
        if why:  # refused once, with a reason: the goal in force (if any) goes on
            self.refused += 1
            self.bus.publish(
                M.GoalStatus(
                    goal.id,
                    self.robot,
                    "failed",
                    reason=f"refused: {why}",
                    time=self.bus.clock.now(),
                )
            )
            return
        if self.goal is not None:
            self._status("preempted", reason=f"replaced by goal {goal.id}")
        self.goal, self.plan, self.start = goal, None, None
        self.waiting, self.last_tick, self.approach = False, None, None
        self.group_key = f"{goal.start_time:.6f}:{goal.group}" if goal.group else ""
        self.slowest = {}
        self.paced: float | None = None
        self.finalizing, self.jumped, self.prev_togo = goal.mode == "pose", False, None
        if goal.mode == "stop":
            self._status("succeeded")
            self._idle()
            self._send(0.0, 0.0, 0.0, -1)
            return
        if not self.listening:  # the poses (and on them, the clock) from the next step on
            self.listening = True
            self.bus.subscribe(OwnPose, self._on_poses, queue_length=1)
            self.bus.hold_clock(True)

    @staticmethod
    def _invalid(g: M.Goal) -> str:
        """Why a goal cannot be taken ("" if it can)."""
        if g.mode not in MODES:
            return f"unknown mode {g.mode!r} (known: {', '.join(MODES)})"
        if g.track not in TRACKS:
            return f"unknown track {g.track!r} (known: {', '.join(TRACKS)})"
        for name in _NUMBERS:
            v = getattr(g, name)
            if not math.isfinite(v):
                return f"{name} is {v} (not finite)"
        if g.vmax < 0 or g.amax < 0:
            return f"negative limits: vmax {g.vmax}, amax {g.amax}"
        return ""

    def _on_group_progress(self, p: M.GroupProgress, env: ipc.Envelope) -> None:
        if p.group == self.group_key and p.robot != self.robot:
            self.slowest[p.robot] = (p.progress, p.time)

    def _plan_time(self, tau: float, t_next: float) -> float:
        """The plan time to aim for at ``t_next``: where the slowest member driving a real
        robot had got to, moved on by the time since it said so (behind or ahead of the
        clock: the group keeps its shape around the member it cannot command exactly);
        its own when no such member has reported. Filtered (:data:`PACE_GAIN`)."""
        if not self.slowest:
            return tau
        assert self.plan is not None
        p = min(p + max(0.0, t_next - t) for p, t in self.slowest.values())
        aim = min(max(p, 0.0), self.plan.profile.duration)
        prev = self.paced
        self.paced = (
            aim if prev is None else prev + self.step + PACE_GAIN * (aim - prev - self.step)
        )
        return min(max(self.paced, 0.0), self.plan.profile.duration)

    def _progress(self, pose: Pose, tau: float) -> float:
        """How far along its plan it really is (plan time whose pose is nearest)."""
        assert self.plan is not None and self.start is not None
        lo, hi = max(0.0, tau - 0.5), min(tau + 0.5, self.plan.profile.duration)
        for _ in range(3):  # coarse to fine: 8 samples a round
            ts = [lo + (hi - lo) * i / 8 for i in range(9)]
            best = min(ts, key=lambda t: self.plan.pose(self.start, t).distance(pose))
            span = (hi - lo) / 8
            lo, hi = max(0.0, best - span), min(self.plan.profile.duration, best + span)
        return (lo + hi) / 2

    def _on_switched(self, s: Switched, env: ipc.Envelope) -> None:
        if s.robot == self.robot:
            self.real = s.real if s.tracking else ""
            self.lead = s.lag_s if s.tracking else 0.0
            self.drive = s.drive if s.tracking else self.kind.drive

    def _on_real_lost(self, lost: RealLost, env: ipc.Envelope) -> None:
        # The real robot it drives stopped reporting: stop commanding it, and fail the goal
        # so that the task above hears (behaviors.commands.RealRobotLost).
        if lost.robot != self.robot or self.goal is None:
            return
        self._status(
            "failed", reason=f"{REAL_LOST} {lost.real}: nothing from it for {lost.silent_s:.2f} s"
        )
        self._idle()
        self._send(0.0, 0.0, 0.0, -1)

    def _idle(self) -> None:
        self.goal = None
        if self.listening:
            self.listening = False
            self.bus.unsubscribe(OwnPose, self._on_poses)
            self.bus.hold_clock(False)

    def _make_plan(self, g: M.Goal) -> Plan | None:
        k = self.kind
        # A goal's own limits (a group's, a slow approach) only ever lower the kind's.
        if g.mode == "line":
            v, a = _capped(g.vmax, k.max_speed), _capped(g.amax, k.max_accel)
            return LinePlan(g.dx, g.dy, Profile(math.hypot(g.dx, g.dy), v, a))
        if g.mode == "rotate":
            v, a = _capped(g.vmax, k.max_turn_rate), _capped(g.amax, k.max_turn_accel)
            return RotatePlan(Profile(g.angle, v, a))
        if g.mode == "rotate_about":
            assert self.start is not None
            r = math.hypot(self.start.x - g.px, self.start.y - g.py)
            w = _capped(g.vmax, min(k.max_turn_rate, k.max_speed / r if r > 1e-9 else math.inf))
            a = _capped(g.amax, min(k.max_turn_accel, k.max_accel / r if r > 1e-9 else math.inf))
            return RotateAboutPlan(g.px, g.py, Profile(g.angle, w, a))
        return None

    def _infeasible(self, g: M.Goal, start: Pose) -> str:
        """Why the base it drives cannot follow ``g`` from ``start`` ("" if it can): a
        differential one moves along its heading only, and rotates only about a point on
        its axle line (a taxi-cab move, ``move_to``, turns to face its line first)."""
        if self.drive != "differential":
            return ""
        if g.mode == "line":
            why = differential_trouble(start, line=(g.dx, g.dy))
        elif g.mode == "rotate_about":
            why = differential_trouble(start, about=(g.px, g.py))
        elif g.mode == "pose":
            why = differential_trouble(start, line=(g.x - start.x, g.y - start.y))
        else:
            why = ""
        return f"{self.robot} drives a differential base: {why}" if why else ""

    def _goal_pose(self) -> Pose:
        g = self.goal
        assert g is not None and self.start is not None
        if g.mode == "pose":
            return Pose(g.x, g.y, g.theta)
        assert self.plan is not None
        return self.plan.pose(self.start, self.plan.profile.duration)

    def _announce_end(self, behind: float = 0.0) -> None:
        """Say (as an "active" status) when the plan is now due to end, ``behind`` s late
        (keeping pace with a real member), if that moved by more than :data:`ANNOUNCE_S`
        since it was last said: a timeout scaled to the motion follows it through holds,
        stalls and a group's pace."""
        if self.plan is None:
            return
        ends_at = self.start_time + self.plan.profile.duration + max(0.0, behind)
        if abs(ends_at - self.announced_end) > ANNOUNCE_S:
            self.announced_end = ends_at
            self._status("active", ends_at=ends_at)

    def _status(
        self,
        state: str,
        error_m: float = 0.0,
        error_rad: float = 0.0,
        reason: str = "",
        ends_at: float = -1.0,
    ) -> None:
        g = self.goal
        if g is not None:
            self.bus.publish(
                M.GoalStatus(
                    g.id,
                    self.robot,
                    state,
                    error_m,
                    error_rad,
                    self.jumped,
                    reason,
                    self.bus.clock.now(),
                    *((h.x, h.y, h.theta) if (h := self.here) is not None else (0.0,) * 3),
                    ends_at,
                )
            )

    # ------------------------------------------------------------- control

    def _on_poses(self, poses: OwnPose, env: ipc.Envelope) -> None:
        me = poses.robot
        if me.name != self.robot:
            return
        pose = Pose(me.x, me.y, me.theta)
        self.here = pose
        now = time.time()
        age = now - poses.stamp
        self.pose_ages.append(age)
        self.pose_sender.append(env.sent_at - poses.stamp)
        self.pose_waits.append(now - env.received_at)
        g = self.goal
        if g is None:
            return
        # Held by the simulator, it stands where the pose says: nothing to predict.
        if self.predict and not self.real and not me.held and 0.0 < age <= PREDICT_MAX_S:
            pose = integrate(pose, *self.twist, age)  # where it is now
        # The bus clock: simulated time in lockstep (taken from these very poses), the wall
        # clock in realtime, the same clock the executives choose group start times on.
        now = self.bus.clock.now()
        t_next = now + self.step
        gap_from = self.last_tick
        self.last_tick = now
        if self.start is None:
            if me.held:
                self._send(0.0, 0.0, 0.0, poses.step)
                return  # not begun: it begins once it is let go
            if g.start_time >= 0 and t_next <= g.start_time + 1e-9:
                return  # not yet: the group starts together
            self.start = pose
            self.start_time = g.start_time if g.start_time >= 0 else now
            why = self._infeasible(g, pose)
            if why:
                self.refused += 1
                self._status("failed", reason=f"refused: {why}")
                self._idle()
                self._send(0.0, 0.0, 0.0, poses.step, force=True)
                return
            self.plan = self._make_plan(g)
            self.announced_end = -1.0
            if self.plan is None:
                self._status("active")
            self._announce_end()
        if self.plan is not None and not self.finalizing and g.track == "plan":
            if me.held or self._stood_still(pose, gap_from, now):
                # Stopped (or it stood still here): the rest of the plan from where the
                # robot is, from rest, never a dash to where the plan's clock has got to.
                self._retime(pose, now)
                self._announce_end()
                if me.held:
                    self.waiting = True
                    self._send(0.0, 0.0, 0.0, poses.step, force=True)
                    return
            elif self.waiting:
                # Let go: the rest begins when the simulator let go of it, the same moment
                # for every member of its group, however late this pose came.
                self.waiting = False
                self.start_time = me.released if 0 <= me.released <= now else now
                self._announce_end()
        goal_pose = self._goal_pose()
        err, err_rad = pose.distance(goal_pose), abs(pose.angle_to(goal_pose))
        # A plan is done when its time is up (it lands on the goal then), not when the
        # robot merely passes near the goal on the way.
        plan_over = (
            self.plan is None
            or self.finalizing
            or now >= self.start_time + self.plan.profile.duration - 1e-9
        )
        unicycle_real = self.real and self.drive == "differential"
        if plan_over and self._there(pose, goal_pose, err, err_rad):
            self._status("succeeded", err, err_rad)
            self._idle()
            self._send(0.0, 0.0, 0.0, poses.step)
            return
        if unicycle_real and plan_over:
            twist = self._finish_unicycle(pose, goal_pose)
        elif g.track == "velocity" and g.mode == "rotate_about" and not self.finalizing:
            twist = self._velocity_mode(pose, goal_pose, g)
        elif self.finalizing or self.plan is None:
            if self.real:
                twist = self._closed(pose, goal_pose, goal_pose, goal_pose)
            else:
                twist = twist_to(pose, goal_pose, self.step)
        else:
            twist = self._following(pose, now, t_next)
        if self.drive == "differential":  # its plan has none: what is left is rounding
            twist = (twist[0], 0.0, twist[2])
        self._send(*self._saturated(twist, now), poses.step)

    def _there(self, pose: Pose, goal_pose: Pose, err: float, err_rad: float) -> bool:
        """Whether the robot is on its goal, within the tolerances of the base it drives (a
        differential real one: up to :data:`LATERAL_DONE_M` sideways)."""
        done_m, done_rad = (REAL_DONE_M, REAL_DONE_RAD) if self.real else (DONE_M, DONE_RAD)
        if self.real and self.drive == "differential":  # its next line takes that out
            e = pose.relative(goal_pose)
            return abs(e.x) <= done_m and abs(e.y) <= LATERAL_DONE_M and err_rad <= done_rad
        return err <= done_m and err_rad <= done_rad

    def _following(self, pose: Pose, now: float, t_next: float) -> tuple[float, float, float]:
        """The twist that follows the plan: to its pose at the next step (a group member,
        at the pace of the slowest real one), or, driving a real robot, its own twist
        looked ahead by the robot's lag with a correction (:meth:`_closed`)."""
        assert self.plan is not None and self.start is not None
        tau = min(t_next - self.start_time, self.plan.profile.duration)
        if self.real and self.group_key:  # it may lag: tell the others how far it is
            now_tau = min(max(0.0, now - self.start_time), self.plan.profile.duration)
            self.bus.publish(
                M.GroupProgress(self.group_key, self.robot, self._progress(pose, now_tau), now)
            )
        elif self.group_key:
            tau = self._plan_time(tau, t_next)
            if self.slowest:
                self._announce_end(t_next - self.start_time - tau)
        if not self.real:
            return twist_to(pose, self.plan.pose(self.start, tau), self.step)
        # The feedforward looks ahead by the robot's lag: what it commands now is what it
        # will be doing then (a first-order lag delays it by about that).
        end = self.plan.profile.duration
        here_tau = min(max(0.0, now - self.start_time), end)
        ahead = min(here_tau + self.lead, end)
        before = self.plan.pose(self.start, ahead)
        after = self.plan.pose(self.start, min(ahead + self.step, end))
        reference = self.plan.pose(self.start, here_tau)
        return self._closed(pose, before, after, reference)

    def _stood_still(self, pose: Pose, since: float | None, now: float) -> bool:
        """After a gap of more than :data:`STALL_PERIODS` since the last pose (this process
        or the bus stood still), whether the robot stood still too (a driver's watchdog
        stopped it): it is behind its plan by more than half of what the plan moved on
        meanwhile. A robot that went on with its twist is near its plan: nothing to
        re-time."""
        if since is None or now - since <= STALL_PERIODS * self.step:
            return False
        assert self.plan is not None and self.start is not None
        prof, t0 = self.plan.profile, self.start_time
        then = prof.at(min(max(0.0, since - t0), prof.duration))
        expected = prof.at(min(max(0.0, now - t0), prof.duration))
        behind = abs(expected - self.plan.progress(self.start, pose, expected))
        return behind > 0.5 * abs(expected - then) > 0.0

    def _retime(self, pose: Pose, now: float) -> None:
        """Replace the plan by what is left of it from where the robot is, from rest,
        starting ``now`` (its limits unchanged)."""
        assert self.plan is not None and self.start is not None
        end = self.plan.profile.duration
        expected = self.plan.profile.at(min(max(0.0, now - self.start_time), end))
        done = self.plan.progress(self.start, pose, expected)
        self.plan, self.start = self.plan.rest(self.start, done)
        self.start_time = now
        if not self.waiting:
            self.retimed += 1

    def _closed(
        self, pose: Pose, before: Pose, after: Pose, reference: Pose
    ) -> tuple[float, float, float]:
        """For a real robot: the plan's own twist from ``before`` to ``after`` (one step),
        expressed in the robot's body frame, plus a correction toward where the plan is now
        (``reference``) at :data:`REAL_GAIN`."""
        fx, fy, fw = twist_to(before, after, self.step)  # in the plan's body frame
        c, s = math.cos(before.theta - pose.theta), math.sin(before.theta - pose.theta)
        ff = (c * fx - s * fy, s * fx + c * fy, fw)
        e = pose.relative(reference)  # where the plan is, in its body frame
        k = REAL_GAIN
        if self.drive == "differential":
            return unicycle.track(ff, e, k)
        return (ff[0] + k * e.x, ff[1] + k * e.y, ff[2] + k * wrap(e.theta))

    def _finish_unicycle(self, pose: Pose, goal_pose: Pose) -> tuple[float, float, float]:
        """A differential real base at its plan's end: the error ahead and of heading taken
        out in place; one sideways of more than :data:`LATERAL_DONE_M`, by an approach
        (turn to face the goal, drive, turn back: :class:`behaviors.unicycle.Approach`)."""
        e = pose.relative(goal_pose)  # the goal in its body frame
        if self.approach is None and abs(e.y) > LATERAL_DONE_M:
            self.approach = unicycle.Approach(
                True,
                APPROACH_GAIN,
                APPROACH_V,
                min(APPROACH_W, self.kind.max_turn_rate),
                REAL_DONE_M,
                REAL_DONE_RAD,
                LATERAL_DONE_M,
            )
        if self.approach is not None:
            twist = self.approach.twist(e)
            if twist is not None:
                return twist
            self.approach = None
        return unicycle.track((0.0, 0.0, 0.0), e, REAL_GAIN)

    def _velocity_mode(self, pose: Pose, goal_pose: Pose, g: M.Goal) -> tuple[float, float, float]:
        """Constant-rate rotation about the point, watching the angle to go for a jump."""
        assert self.start is not None
        sign = math.copysign(1.0, g.angle)
        now = math.atan2(pose.y - g.py, pose.x - g.px)
        goal = math.atan2(goal_pose.y - g.py, goal_pose.x - g.px)
        togo = sign * wrap(goal - now)  # > 0: still to go; the goal is at 0
        prev, self.prev_togo = self.prev_togo, togo
        half = math.pi / 2
        if prev is not None and 0 < prev < half and -half < togo <= 0:
            self.jumped, self.finalizing = True, True  # it jumped across the goal
            return twist_to(pose, goal_pose, self.step)
        rate = g.vmax or self.kind.max_turn_rate
        # The twist of a rotation about (px, py) at `rate`, in the body frame.
        rel = pose.relative(Pose(g.px, g.py, pose.theta))
        w = sign * rate
        return (w * rel.y, -w * rel.x, w)

    def _saturated(
        self, twist: tuple[float, float, float], now: float
    ) -> tuple[float, float, float]:
        """The twist within the kind's limits of speed and turn rate, and its speed-up from
        the twist in force within the kind's accelerations over the time since that was
        sent (one control period at least, :data:`STALL_PERIODS` at most; the whole twist
        scaled: the robot keeps to its line or arc). A plan followed as it is needs
        neither; a correction after a fault does."""
        ratio = over_limit(twist, self.kind)
        scale = 1.0 if ratio <= 1.0 + SLACK else 1.0 / ratio
        bounded = (twist[0] * scale, twist[1] * scale, twist[2] * scale)
        dt = min(max(now - self.sent_at, self.step), STALL_PERIODS * self.step)
        scale *= speed_up_scale(self.twist, bounded, self.kind, dt)
        if scale >= 1.0:
            return twist
        self.saturated += 1
        return twist[0] * scale, twist[1] * scale, twist[2] * scale

    def _send(self, vx: float, vy: float, w: float, step: int, force: bool = False) -> None:
        moving = bool(vx or vy or w)
        if not moving and not self.moving and not force:
            return  # already still: nothing to say
        self.moving = moving
        self.twist = (vx, vy, w)
        self.sent_at = self.bus.clock.now()
        self.bus.publish(VelocityCommand(self.robot, vx, vy, w, step, time.time()))
