"""Behavior blocks: closed loops with the controller and the world, one process per robot.

A :class:`~behaviors.messages.BehaviorRequest` (a bus query) starts a block;
the reply, a :class:`~behaviors.messages.BehaviorResult`, is sent when the
block ends: success, failure with a reason, or timeout (on the bus clock).
One block runs at a time per robot; a new request preempts the running one.

Blocks, one entry each in :mod:`behaviors.registry`: ``move_to`` (a straight line with
the heading held, then a rotation in place: the paper's taxi-cab moves), ``translate``,
``rotate``, ``rotate_about``, ``follow`` (a group member's share of a group primitive),
``move_until_contact``, ``grab``, ``release``, ``lift``, ``hold``, ``stop``, and any a
user adds there.
After a motion, the result carries the controller's final error: the pose is
re-sampled when the action completes, as the paper's executive did.

Run: ``python -m behaviors.layer --scenario FILE --robot NAME --part behaviors``.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import ipc
from behaviors import messages as M
from behaviors.plans import facing
from behaviors.registry import BEHAVIORS, BehaviorKind, load_plugins
from simulator import messages as S
from simulator.geometry import Pose

# A motion's timeout, when the request leaves it to the motion (``timeout`` 0): until the
# controller says when its plan ends, START_ALLOWANCE_S to begin (a group's start a
# little ahead, a first pose); then the plan's end, plus SLACK of its remaining duration,
# plus MARGIN_S to settle on the goal. It follows the plan through holds and stalls, by
# HOLDS_S at most in all: a motion held for longer (a partner that never comes back) fails.
START_ALLOWANCE_S = 30.0
SLACK = 0.5
MARGIN_S = 10.0
HOLDS_S = 60.0


def scaled_deadline(now: float, ends_at: float) -> float:
    """When a motion whose plan ends at ``ends_at`` (bus clock) times out, seen at ``now``."""
    return ends_at + SLACK * max(0.0, ends_at - now) + MARGIN_S


_LOADED: list[str] | None = None  # the plugin modules imported ($SYNDICATE_BEHAVIORS)


def _load_plugins_once() -> None:
    global _LOADED
    if _LOADED is None:
        _LOADED = load_plugins()


class _Running:
    """The block in progress: its request, how to answer, and its steps."""

    def __init__(
        self, req: M.BehaviorRequest, env: ipc.Envelope, started: float, kind: BehaviorKind
    ) -> None:
        self.req, self.env, self.started, self.kind = req, env, started, kind
        self.goals: list[M.Goal] = []  # still to send, in order (move_to has two)
        self.goal_id = -1
        self.timer: ipc.Timer | None = None
        self.cap: float | None = None  # a scaled timeout's latest deadline (bus clock)
        self.done = False


class Behaviors:
    """The behavioral layer of one robot.

    Args:
        bus: its module.
        robot: the robot's name.
        simulator: the simulator's (or the robot driver's) module name.
        drive: its base's kinematics (its kind's ``drive``); while it tracks a real robot,
            that one's (:class:`~simulator.messages.Switched`). A differential base's
            ``move_to`` turns to face along its line first.
    """

    def __init__(
        self, bus: ipc.Module, robot: str, simulator: str = "simulator", drive: str = "omni"
    ) -> None:
        _load_plugins_once()
        self.bus, self.robot, self.simulator = bus, robot, simulator
        self.own_drive = self.drive = drive
        self.controller = f"{robot}.controller"
        self.running: _Running | None = None
        self._ids = itertools.count(1)
        bus.subscribe(M.BehaviorRequest, self._on_request)
        bus.subscribe(M.GoalStatus, self._on_status)
        bus.subscribe(S.ContactEvent, self._on_contact)
        bus.subscribe(S.Switched, self._on_switched)

    def _on_switched(self, s: S.Switched, env: ipc.Envelope) -> None:
        if s.robot == self.robot:
            self.drive = s.drive if s.tracking else self.own_drive

    # ------------------------------------------------------------ requests

    def _on_request(self, req: M.BehaviorRequest, env: ipc.Envelope) -> None:
        if not env.is_query:
            return
        if req.robot != self.robot:
            self.bus.respond(env, self._result(req, False, f"this is {self.robot}'s behaviors"))
            return
        if self.running is not None:
            self._finish(False, f"preempted by {req.behavior}")
        kind = BEHAVIORS.get(req.behavior)
        if kind is None:
            known = ", ".join(sorted(BEHAVIORS))
            why = f"bad request: unknown behavior {req.behavior!r} (known: {known})"
            self.bus.respond(env, self._result(req, False, why))
            return
        run = self.running = _Running(req, env, self.bus.clock.now(), kind)
        if req.timeout <= 0 and not kind.motion:
            self._finish(False, f"bad request: timeout {req.timeout} (only a motion's scales)")
            return
        self._arm(run, req.timeout if req.timeout > 0 else START_ALLOWANCE_S)
        try:
            self._start(run)
        except (KeyError, ValueError) as exc:
            self._finish(False, f"bad request: {exc}")

    def _arm(self, run: _Running, after: float) -> None:
        """(Re)set the block's timeout to ``after`` s from now on the bus clock."""
        if run.timer is not None:
            run.timer.cancel()
        run.timer = self.bus.call_later(after, lambda t, now: self._timeout(run))

    def _start(self, run: _Running) -> None:
        req, kind = run.req, run.kind
        if kind.goals is not None:
            goals = kind.goals(self.robot, req.args, req.text or {})
            if self.drive != "differential":
                goals = [g for g in goals if g.mode != "pose_face"]
            run.goals = goals
            self._next_goal(run)
        elif kind.ask is not None:
            assert kind.answer is not None
            answer = kind.answer
            self.bus.query_notify(
                kind.ask(self.robot, req),
                lambda r, env: self._answered(run, answer, r),
                to=self.simulator,
                on_error=self._on_query_error,
            )
        else:
            assert kind.hold_s is not None
            self.bus.call_later(
                kind.hold_s(req),
                lambda t, now: self._finish(True) if self.running is run else None,
            )

    def _answered(self, run: _Running, answer, reply: Any) -> None:
        if self.running is run:
            ok, reason, fields = answer(reply, run.req)
            self._finish(ok, reason, **fields)

    def _next_goal(self, run: _Running) -> None:
        g = run.goals.pop(0)
        g.id = next(self._ids)
        run.cap = None  # each leg (move_to has two) followed through its own holds
        if g.mode in ("pose_face", "pose_line", "pose_rotate"):
            # Relative to where the robot is when this leg starts: ask the world.
            self.bus.query_notify(
                S.WorldQuery(),
                lambda st, e: self._send_leg(run, g, st),
                to=self.simulator,
                on_error=self._on_query_error,
            )
            return
        run.goal_id = g.id
        self.bus.publish(g, to=self.controller)

    def _send_leg(self, run: _Running, g: M.Goal, state: S.WorldState) -> None:
        if self.running is not run:
            return
        me = next(r for r in state.robots if r.name == self.robot)
        if g.mode == "pose_face":  # turn to face along the line: the short way
            g.mode, g.theta = "pose_rotate", facing(Pose(me.x, me.y, me.theta), g.x, g.y)
        if g.mode == "pose_line":
            g.mode, g.dx, g.dy = "line", g.x - me.x, g.y - me.y
        else:
            # The short way, as atan2 gives it: wrap()'s fmod differs in the last bits, and
            # that moved the default demo by 22 steps of 36,006.
            g.mode, g.angle = (
                "rotate",
                math.atan2(math.sin(g.theta - me.theta), math.cos(g.theta - me.theta)),
            )
        run.goal_id = g.id
        self.bus.publish(g, to=self.controller)

    # -------------------------------------------------------------- events

    def _on_status(self, st: M.GoalStatus, env: ipc.Envelope) -> None:
        run = self.running
        if run is None or st.robot != self.robot or st.id != run.goal_id:
            return
        if st.state == "active":
            if run.req.timeout <= 0 and st.ends_at >= 0:  # scaled to the plan, as it is now
                now = self.bus.clock.now()
                deadline = scaled_deadline(now, st.ends_at)
                if run.cap is None:
                    run.cap = deadline + HOLDS_S
                self._arm(run, min(deadline, run.cap) - now)
            return
        if st.state != "succeeded":
            self._finish(False, st.reason or f"the controller reports {st.state}")
            return
        if run.kind.until_contact and not run.done:
            dist = math.hypot(run.req.args["dx"], run.req.args["dy"])
            self._finish(False, f"no contact within {dist:.3f} m")
            return
        if run.goals:
            self._next_goal(run)
            return
        self._finish(
            True,
            error_m=st.error_m,
            error_rad=st.error_rad,
            jumped=st.jumped,
            end_x=st.x,
            end_y=st.y,
            end_theta=st.theta,
        )

    def _on_contact(self, c: S.ContactEvent, env: ipc.Envelope) -> None:
        run = self.running
        if run is None or not run.kind.until_contact or not c.touching:
            return
        text = run.req.text or {}
        if c.robot != text.get("sensor", self.robot):
            return
        if run.req.part and c.part != run.req.part:
            return
        self.bus.publish(M.Goal(next(self._ids), self.robot, "stop"), to=self.controller)
        self._finish(True, part=c.part, contact_x=c.x, contact_y=c.y)

    def _on_query_error(self, exc: ipc.QueryError) -> None:
        self._finish(False, str(exc))

    def _timeout(self, run: _Running) -> None:
        if self.running is run:
            if run.kind.motion:
                self.bus.publish(M.Goal(next(self._ids), self.robot, "stop"), to=self.controller)
            took = self.bus.clock.now() - run.started
            why = "set by the request" if run.req.timeout > 0 else "scaled to the motion"
            self._finish(False, f"timed out after {took:.1f} s ({why})", timeout=True)

    # -------------------------------------------------------------- ending

    def _result(
        self, req: M.BehaviorRequest, ok: bool, reason: str = "", **kw: Any
    ) -> M.BehaviorResult:
        return M.BehaviorResult(ok, req.robot, req.behavior, reason, **kw)

    def _finish(self, ok: bool, reason: str = "", timeout: bool = False, **kw: Any) -> None:
        run = self.running
        if run is None or run.done:
            return
        run.done = True
        self.running = None
        if run.timer is not None:
            run.timer.cancel()
        elapsed = self.bus.clock.now() - run.started
        self.bus.respond(run.env, self._result(run.req, ok, reason, elapsed=elapsed, **kw))
