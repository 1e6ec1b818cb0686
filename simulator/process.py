"""The simulator as a bus module, in its own process or embedded.

Two clock modes:

- ``lockstep``: the simulator owns time. Each step it publishes the poses and
  a ``ClockTick``, then waits until the whole system is quiescent (every
  reaction to that step, however many hops, has been handled: see
  :meth:`ipc.Module.await_quiet`), then integrates the commanded twists over
  the step. Deterministic, and as fast as the machine allows. A process that
  holds a step up longer than the quiet timeout is named in the error.
- ``realtime``: integrates the latest commands over real elapsed time and
  publishes poses at the pose rate, as the paper's simulator did. Latency is real.

Run: ``python -m simulator --scenario FILE [--mode lockstep] [--wait-for a,b]``.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from collections.abc import Callable

import ipc
from simulator import messages as M
from simulator.geometry import Pose, wrap
from simulator.guard import CommandGuard
from simulator.model import DRIVES, DataError, Scenario, load_scenario
from simulator.tracking import RealLinks, Tracking
from simulator.world import CommandedVelocity, World

log = logging.getLogger("simulator")
DEADLINE_PERIODS = 3


class Simulator:
    """Serves a :class:`World` on the bus.

    Args:
        bus: the module to serve on (its name is the simulator's).
        world: the world to simulate.
        mode: ``lockstep`` or ``realtime``.
        quiet_timeout: lockstep: wall seconds a step may take before the
            processes holding it up are reported.
    """

    def __init__(
        self, bus: ipc.Module, world: World, mode: str = "lockstep", quiet_timeout: float = 10.0
    ) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime', got {mode!r}")
        self.bus, self.world, self.mode = bus, world, mode
        self.step = world.scenario.step
        if world.guard is None:  # a world a script set up: bounded here as any other
            world.guard = CommandGuard(command_deadline(world.scenario))
        self.quiet_timeout = quiet_timeout
        self.stopped = False
        self.ready: set[str] = set()
        self.commands = 0
        self.released: dict[str, float] = {}  # robot -> when its last hold ended (bus clock)
        self.late_commands = 0  # lockstep: commands computed from an earlier step's poses
        bus.subscribe(M.VelocityCommand, self._on_velocity)
        bus.subscribe(M.GrabRequest, self._on_grab)
        bus.subscribe(M.ReleaseRequest, self._on_release)
        bus.subscribe(M.LiftRequest, self._on_lift)
        bus.subscribe(M.WorldQuery, lambda q, e: self.state())
        bus.subscribe(M.AllowContact, self._on_allow)
        bus.subscribe(M.StopRequest, self._on_stop)
        # The real/sim switch (simulator.tracking): real robots heard, robots tracking one.
        self.reals = RealLinks(bus)
        self.tracking: dict[str, Tracking] = {}
        bus.subscribe(M.SwitchToReal, self._on_switch_to_real)
        bus.subscribe(M.SwitchToSim, self._on_switch_to_sim)
        bus.subscribe(M.TrackingQuery, self._on_tracking_query)
        bus.on_central(self._on_central)
        M.answer_ready(bus)  # others may ask before the clock starts

    # ------------------------------------------------------------- handlers

    def _on_velocity(self, cmd: M.VelocityCommand, env: ipc.Envelope) -> None:
        if cmd.robot not in self.world.robots:
            log.warning("velocity for unknown robot %r from %s", cmd.robot, env.sender)
            return
        self.commands += 1
        if self.mode == "lockstep" and cmd.step != self.world.steps:
            self.late_commands += 1
        if not self.world.command(cmd.robot, cmd.vx, cmd.vy, cmd.omega, cmd.step, env.sender):
            refused = self.world.guard.counts.refused if self.world.guard else {}
            if refused.get(env.sender) == 1:  # said once per sender; every one is counted
                log.warning(
                    "refused a velocity for %s from %s: (%r, %r, %r) is not finite or far "
                    "beyond its kind's limits",
                    cmd.robot,
                    env.sender,
                    cmd.vx,
                    cmd.vy,
                    cmd.omega,
                )
            return
        track = self.tracking.get(cmd.robot)
        if track is not None:  # one controller for both: its twist drives the real robot
            # A body twist is the same in any world frame: it goes through untransformed.
            self.bus.publish(
                M.RealTwist(track.link.name, cmd.vx, cmd.vy, cmd.omega, self.bus.clock.now()),
                to=track.link.name,
            )

    def _on_central(self, state: str) -> None:
        if state == "lost":
            # Nobody can command the robots while the bus is down: stop them all, as a real
            # base's driver does for want of commands. Each stays held (its poses say so)
            # until its controller has spoken again, and re-timed its plan from there.
            if self.world.guard is not None:
                self.world.guard.expire()
            else:
                for name in self.world.robots:
                    self.world.stop(name)
            log.warning("central lost: every robot stopped until it is back")

    # ------------------------------------------------------- the switch

    def _to_real(self, robot: str, tool: str, on: bool) -> None:
        """A tracked robot's tool command goes to its real robot too."""
        track = self.tracking.get(robot)
        if track is not None:
            self.bus.publish(M.RealTool(track.link.name, tool, on), to=track.link.name)

    def _on_switch_to_real(self, q: M.SwitchToReal, env: ipc.Envelope) -> M.SwitchResult:
        robot = self.world.robots.get(q.robot)
        if robot is None:
            return M.SwitchResult(False, q.robot, q.real, f"no robot named {q.robot!r}")
        now = self.bus.clock.now()
        link = self.reals.links.get(q.real)
        if link is None or not link.present(now):
            return M.SwitchResult(False, q.robot, q.real, f"{q.real} is not present")
        if self.mode == "lockstep" and link.clock != "bus":
            return M.SwitchResult(
                False,
                q.robot,
                q.real,
                f"{q.real} runs on its own wall clock: lockstep cannot wait for it "
                "(run in realtime, or use a stand-in stepped in lockstep)",
            )
        if q.robot in self.tracking:
            return M.SwitchResult(False, q.robot, q.real, f"{q.robot} already tracks a robot")
        if q.drive not in DRIVES:
            known = ", ".join(DRIVES)
            return M.SwitchResult(
                False, q.robot, q.real, f"drive: {q.drive!r} is not one of {known}"
            )
        track = Tracking(link, Pose(q.x, q.y, q.theta), q.max_age_s, self.bus.clock.now)
        there = track.current()
        if there is None:
            return M.SwitchResult(
                False, q.robot, q.real, f"no odometry from {q.real} younger than {q.max_age_s} s"
            )
        jump = robot.pose.distance(there), abs(wrap(there.theta - robot.pose.theta))
        robot.source, robot.pose = track, there
        self.tracking[q.robot] = track
        self.bus.publish(M.Switched(q.robot, q.real, True, q.lag_s, q.drive))
        self._changed(f"{q.robot} tracks {q.real}")
        return M.SwitchResult(True, q.robot, q.real, "", *jump)

    def _on_switch_to_sim(self, q: M.SwitchToSim, env: ipc.Envelope) -> M.SwitchResult:
        track = self.tracking.pop(q.robot, None)
        if track is None:
            return M.SwitchResult(False, q.robot, "", f"{q.robot} tracks no real robot")
        robot = self.world.robots[q.robot]
        # From where the real robot was: no jump. The real one is told to stop.
        robot.source = CommandedVelocity()
        self.world.stop(q.robot)
        self.bus.publish(M.RealTwist(track.link.name, 0.0, 0.0, 0.0), to=track.link.name)
        self.bus.publish(M.Switched(q.robot, track.link.name, False))
        self._changed(f"{q.robot} back to simulation")
        return M.SwitchResult(True, q.robot, track.link.name)

    def _on_tracking_query(self, q: M.TrackingQuery, env: ipc.Envelope) -> M.TrackingState:
        track = self.tracking.get(q.robot)
        if track is None:
            return M.TrackingState(q.robot, "", 0.0, 0, 0.0, 1.0, 0.0, 0)
        link, fit = track.link, track.link.fit
        return M.TrackingState(
            q.robot,
            link.name,
            link.age(self.bus.clock.now()),
            track.stale,
            fit.offset if fit else 0.0,
            fit.rate if fit else 1.0,
            fit.offset_sd if fit else float("inf"),
            link.probes,
        )

    def _check_presence(self) -> None:
        now = self.bus.clock.now()
        for name, track in list(self.tracking.items()):
            if track.link.present(now):
                continue
            # Lost: it is stopped where it was, and its controller told (it stops commanding).
            del self.tracking[name]
            robot = self.world.robots[name]
            robot.source = CommandedVelocity()
            self.world.stop(name)
            self.bus.publish(M.RealTwist(track.link.name, 0.0, 0.0, 0.0), to=track.link.name)
            self.bus.publish(M.RealLost(name, track.link.name, now, now - track.link.heard))
            self.bus.publish(M.Switched(name, track.link.name, False))
            log.warning("%s: the real robot %s is lost", name, track.link.name)

    def _on_grab(self, q: M.GrabRequest, env: ipc.Envelope) -> M.GrabResult:
        robots = [q.robot, *(q.together or [])]
        unknown = [r for r in robots if r not in self.world.robots]
        if unknown:
            return M.GrabResult(False, q.robot, q.part, f"no robot named {unknown[0]!r}")
        if len(robots) > 1:
            if not q.part:
                return M.GrabResult(False, q.robot, "", "a group grab names its part")
            # All or none: check every tool first, then attach them all in this instant.
            for r in robots:
                ok, _, reason = self.world.can_grab(r, q.part)
                if not ok:
                    return M.GrabResult(False, r, q.part, reason)
        for r in robots:
            ok, part, reason = self.world.grab(r, q.part or None)
            if not ok:
                return M.GrabResult(False, r, part, reason)
            self._to_real(r, "gripper", True)
        self._changed(f"{', '.join(robots)} grabbed {part}")
        return M.GrabResult(True, q.robot, part, "")

    def _on_release(self, q: M.ReleaseRequest, env: ipc.Envelope) -> M.ReleaseResult:
        released = (
            self.world.release(q.robot, q.part or None) if q.robot in self.world.robots else []
        )
        if released:
            self._to_real(q.robot, "gripper", False)
            self._changed(f"{q.robot} released {', '.join(released)}")
        return M.ReleaseResult(q.robot, released)

    def _on_lift(self, q: M.LiftRequest, env: ipc.Envelope) -> M.LiftResult:
        try:
            self.world.set_lift(q.robot, q.up)
        except (KeyError, ValueError) as exc:
            return M.LiftResult(False, str(exc).strip('"'))
        self._to_real(q.robot, "lift", q.up)
        self._changed(f"{q.robot} lift {'up' if q.up else 'down'}")
        return M.LiftResult(True)

    def _on_allow(self, q: M.AllowContact, env: ipc.Envelope) -> M.Ack:
        self.world.allow_contact(q.a, q.b, q.allowed)
        return M.Ack()

    def _on_stop(self, q: M.StopRequest, env: ipc.Envelope) -> M.Ack:
        self.stopped = True
        return M.Ack()

    # -------------------------------------------------------------- state

    def state(self) -> M.WorldState:
        w = self.world
        robots = [
            M.RobotState(
                r.name, r.kind.name, r.pose.x, r.pose.y, r.pose.theta, r.lift_up, list(r.holding)
            )
            for r in w.robots.values()
        ]
        parts = [
            M.PartState(
                p.name, p.kind, p.pose.x, p.pose.y, p.pose.theta, list(p.holders), p.disagreement
            )
            for p in w.parts.values()
        ]
        return M.WorldState(
            w.time,
            w.steps,
            robots,
            parts,
            w.max_disagreement(),
            len(w.collisions),
            w.max_formation_deviation(),
            *self._guard_counts(),
        )

    def _guard_counts(self) -> tuple[int, dict[str, int], int, float, int]:
        g = self.world.guard
        if g is None:
            return 0, {}, 0, 0.0, 0
        c = g.counts
        # Refused by the guard, or dropped on arrival for a value outside its declared
        # range (a NaN, an infinity): by sender.
        refused = dict(c.refused)
        for sender, n in self.bus.refused_by_sender.items():
            refused[sender] = refused.get(sender, 0) + n
        return c.clamped, refused, c.stale_stops, round(c.worst_ratio, 6), c.lateral_dropped

    def layout(self) -> M.Layout:
        w = self.world
        return M.Layout(
            [
                M.RobotShape(
                    r.name,
                    r.kind.name,
                    [s.vertices() for s in r.kind.footprint],
                    r.kind.tool.vertices(),
                    [s.vertices() for s in r.kind.arm],
                )
                for r in w.robots.values()
            ],
            [
                M.PartShape(p.name, p.kind, [s.vertices() for s in p.spec.shapes])
                for p in w.parts.values()
            ],
            self.state(),
        )

    def _changed(self, why: str) -> None:
        self.bus.publish(M.WorldChanged(self.state(), why))

    def poses(self) -> M.Poses:
        w = self.world
        held = w.guard.held if w.guard is not None else ()
        out = self.released
        return M.Poses(
            w.time,
            w.steps,
            [M.RobotPose(n, p.x, p.y, p.theta, n in held, out.get(n, -1.0)) for n, p in w.poses()],
            time.time(),
        )

    def _publish_poses(self) -> None:
        """The step's poses: every robot's, for whoever watches (a viewer, a recording, a
        test), and each robot's own, to its controller alone (:class:`~M.OwnPose`)."""
        poses, bus = self.poses(), self.bus
        bus.publish(poses)
        for r in poses.robots:
            bus.publish(
                M.OwnPose(poses.time, poses.step, r, poses.stamp), to=f"{r.name}.controller"
            )

    def _advance(self, dt: float) -> None:
        if self.tracking:
            self._check_presence()
        guard = self.world.guard
        held, now = (guard.held if guard is not None else set()), self.bus.clock.now()
        collisions, contacts = self.world.advance(dt)
        if guard is not None and held:
            for name in held - guard.held:  # let go now: their plans resume from here
                self.released[name] = now
        t = self.world.time
        observe = getattr(self.bus.clock, "observe", None)
        if observe is not None:  # what it says of this step carries its time
            observe(t)
        for c in collisions:
            log.info("collision %s / %s at (%.3f, %.3f)", c.a, c.b, c.x, c.y)
            self.bus.publish(M.CollisionEvent(c.a, c.b, c.x, c.y, t))
        for c in contacts:
            self.bus.publish(M.ContactEvent(c.robot, c.part, c.x, c.y, c.touching, t))

    # -------------------------------------------------------------- loops

    def wait_ready(self, names: set[str], timeout: float = 30.0) -> None:
        """Wait until every named component answers the ready check (see :func:`wait_ready`);
        in lockstep, then until the start-up traffic has settled."""
        self.ready |= wait_ready(self.bus, names, timeout)
        if self.mode == "lockstep":
            self.bus.await_quiet(self.quiet_timeout)  # start-up traffic done before step 0

    def run(
        self,
        duration: float = math.inf,
        until: Callable[[], bool] | None = None,
        on_step: Callable[[Simulator], None] | None = None,
    ) -> None:
        """Simulate ``duration`` seconds (or until stopped, or ``until()``)."""
        self.bus.publish(self.layout())
        if self.mode == "lockstep":
            self._run_lockstep(duration, until, on_step)
        else:
            self._run_realtime(duration, until, on_step)

    def _run_lockstep(
        self,
        duration: float,
        until: Callable[[], bool] | None,
        on_step: Callable[[Simulator], None] | None,
    ) -> None:
        w, bus, dt = self.world, self.bus, self.step
        observe = getattr(bus.clock, "observe", None)  # a SimClock: the world's time
        while not self.stopped and w.time < duration - 1e-9 and not (until and until()):
            if observe is not None:
                observe(w.time)
            with bus.batch():  # the tick, the poses and the barrier's question: one frame
                bus.publish(ipc.ClockTick(w.time, w.steps))
                self._publish_poses()
                bus.await_quiet(self.quiet_timeout)
            if on_step is not None:
                on_step(self)
            self._advance(dt)
        bus.publish(ipc.ClockTick(w.time, w.steps))
        self._publish_poses()

    def _run_realtime(
        self,
        duration: float,
        until: Callable[[], bool] | None,
        on_step: Callable[[Simulator], None] | None,
    ) -> None:
        w, bus = self.world, self.bus
        period = 1.0 / w.scenario.pose_rate
        start = last = time.monotonic()
        next_pub = start
        while not self.stopped and w.time < duration and not (until and until()):
            now = time.monotonic()
            if now >= next_pub:
                # The poses are of this moment, as their stamp says: advanced to now first
                # (the last advance may be up to a listen's 2 ms old), so that a controller
                # can tell from the stamp how far its robot has moved since.
                self._advance(now - last)
                last = now
                with bus.batch():
                    bus.publish(ipc.ClockTick(w.time, w.steps))
                    self._publish_poses()
                next_pub += period
                if on_step is not None:
                    on_step(self)
            bus.listen(max(0.0, min(next_pub - time.monotonic(), 0.002)))
            now = time.monotonic()
            self._advance(now - last)  # the commands in force, over real elapsed time
            last = now


def command_deadline(scenario: Scenario) -> float:
    """How old a moving command may get before its robot is stopped: three control
    periods (a lockstep step, or a realtime pose period, whichever is longer)."""
    return DEADLINE_PERIODS * max(scenario.step, 1.0 / scenario.pose_rate)


def wait_ready(
    bus: ipc.Module, names: set[str], timeout: float = 30.0, answered: set[str] | None = None
) -> set[str]:
    """Ask each named module the ready check until all have answered.

    A module is asked once it is connected, and again while it answers that it
    does not handle the check yet (it is still setting up). ``answered``, if given,
    is filled as they answer (what was ready when it timed out).

    Raises:
        TimeoutError: naming the modules that did not answer in ``timeout`` wall seconds.
    """
    ready: set[str] = answered if answered is not None else set()
    asking: set[str] = set()
    deadline = time.monotonic() + timeout

    def ask(name: str) -> None:
        asking.add(name)
        bus.query_notify(
            M.ReadyCheck(),
            lambda r, e: ready.add(r.name),
            to=name,
            timeout=1.0,
            on_error=lambda exc: asking.discard(name),
        )

    while not names <= ready:
        if time.monotonic() > deadline:
            missing = ", ".join(sorted(names - ready))
            raise TimeoutError(f"{bus.name}: not ready within {timeout} s: {missing}")
        for name in names - ready - asking:
            if bus.is_connected(name):
                ask(name)
        bus.listen(0.05)
    return ready


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="simulator", description="Run the simulator on the bus.")
    ap.add_argument("--scenario", required=True, help="scenario file (JSON)")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--duration", type=float, default=math.inf, help="simulated seconds")
    ap.add_argument("--name", default="simulator", help="module name on the bus")
    ap.add_argument("--wait-for", default="", help="components (comma-separated) to wait for")
    ap.add_argument("--quiet-timeout", type=float, default=10.0)
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    try:
        world = World(load_scenario(args.scenario))
    except DataError as exc:
        print(f"simulator: {exc}", file=sys.stderr)
        return 2
    # In lockstep its clock is the world's (on demand: it takes no ticks, it makes them),
    # so that what it sends carries the simulated time.
    bus = ipc.Module(args.name, args.central, clock=ipc.lockstep_clock(args.mode == "lockstep"))
    try:
        sim = Simulator(bus, world, args.mode, args.quiet_timeout)
        names = {n for n in args.wait_for.split(",") if n}
        sim.wait_ready(names)
        print("simulator: running", flush=True)
        sim.run(args.duration)
        print(f"simulator: stopped at t={world.time:.3f} s after {world.steps} steps", flush=True)
    except KeyboardInterrupt:
        pass
    except (TimeoutError, ipc.IpcError) as exc:
        print(f"simulator: {exc}", file=sys.stderr)
        return 1
    finally:
        bus.close()
    return 0
