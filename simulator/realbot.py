"""The physical-robot stand-in as its own process: ``python -m simulator.realbot``.

It serves a :class:`simulator.standin.StandIn` (its frame, clock, lag, bias,
noise and watchdog) the way a real base's driver would: it takes body twists
and stops, and gives its pose in its own frame with its own timestamps, at its
own rate, after a transport delay, and a heartbeat. Over our bus it is a module
named after the robot (``real.Twist`` in; ``real.Odometry``, ``real.Heartbeat``
out; ``real.TimeProbe`` answered); ``--transport dds`` speaks ROS 2 instead
(:mod:`simulator.ros2`).

Clocks: in realtime its true time is the wall clock, as hardware's is. In
lockstep (the bus transport only) it is a component of the step like any
other: its true time is the simulation's, its physics advance each step and
what it sends is part of the step, so runs stay deterministic (a real base
cannot be stepped: the switch refuses lockstep with one, see docs/hybrid.md).

Run: ``python -m simulator.realbot --name realbot-1 [--start X,Y,DEG] [--frame X,Y,DEG]
[--clock-offset S] [--clock-drift PPM] [--lag S] [--gain A,B,C] [--bias A,B,C]
[--noise A,B,C] [--seed N] [--rate HZ] [--delay S] [--watchdog S]
[--mode realtime|lockstep] [--transport bus|dds]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import ipc
from simulator import messages as M
from simulator.geometry import Pose
from simulator.model import load_kinds
from simulator.ros2_topics import RosTopics, add_discovery_arguments
from simulator.standin import StandIn, StandInParams

HEARTBEAT_HZ = 10.0
PHYSICS_DT = 0.005  # s: the stand-in's own integration step in realtime


class StandInNode:
    """A stand-in served on a clock: physics, the pose stream, the heartbeat. What it sends
    goes through ``send`` (a transport); commands come in through :meth:`on_twist`."""

    def __init__(
        self,
        name: str,
        bot: StandIn,
        module: ipc.Module,
        send: Callable[[Any], None],
        rate_hz: float = 50.0,
        delay_s: float = 0.005,
        physics_dt: float = PHYSICS_DT,
        publish_truth: bool = False,
    ) -> None:
        if rate_hz <= 0 or delay_s < 0:
            raise ValueError(f"rate must be > 0 and delay >= 0, got {rate_hz} Hz, {delay_s} s")
        self.name, self.bot, self.bus, self.send = name, bot, module, send
        self.delay = delay_s
        self.publish_truth = publish_truth
        self.commands = 0
        self.tools = {"lift": True, "gripper": False}  # what its tools were told last
        # Stepped on the bus clock (a simulated clock): lockstep can wait for it.
        self.clock = "bus" if module.clock.simulated else "wall"
        self.t0 = module.clock.now()
        self.last = self.t0
        module.add_timer(physics_dt, lambda t, now: self._advance(now))
        module.add_timer(1.0 / rate_hz, lambda t, now: self._odometry(now))
        module.add_timer(1.0 / HEARTBEAT_HZ, lambda t, now: self._heartbeat(now))

    def _advance(self, now: float) -> None:
        self.bot.step(now - self.last)
        self.last = now

    def on_twist(self, vx: float, vy: float, omega: float) -> None:
        self._advance(self.bus.clock.now())  # what it did until now, then the new command
        self.bot.command(vx, vy, omega)
        self.commands += 1

    def _odometry(self, now: float) -> None:
        self._advance(now)
        if self.publish_truth:  # for measurements only: a real base has no such thing
            self.bus.publish(self.truth())
        p, (vx, vy, w) = self.bot.odometry(), self.bot.velocity
        msg = M.RealOdometry(self.name, p.x, p.y, p.theta, vx, vy, w, self.bot.clock())
        if self.delay > 0:
            self.bus.call_later(self.delay, lambda t, n: self.send(msg))
        else:
            self.send(msg)

    def _heartbeat(self, now: float) -> None:
        self._advance(now)
        status = (
            "watchdog"
            if self.bot.stopped_by_watchdog
            and self.bot.commanded
            == (
                0.0,
                0.0,
                0.0,
            )
            else "ok"
        )
        self.send(M.RealHeartbeat(self.name, self.bot.clock(), status, self.clock))

    def truth(self) -> M.Truth:
        self._advance(self.bus.clock.now())
        p = self.bot.true_pose
        stops = self.bot.stopped_by_watchdog
        return M.Truth(
            p.x,
            p.y,
            p.theta,
            self.bot.time,
            stops,
            self.commands,
            time.time(),
            self.tools["lift"],
            self.tools["gripper"],
        )

    def time_reply(self, sent: float) -> M.TimeReply:
        self._advance(self.bus.clock.now())
        return M.TimeReply(sent, self.bot.clock())


def serve_on_bus(node_name: str, module: ipc.Module, bot: StandIn, **kw: Any) -> StandInNode:
    """The bus transport: the module is the robot's driver."""
    node = StandInNode(node_name, bot, module, module.publish, **kw)

    def twist(m: M.RealTwist, env: ipc.Envelope) -> None:
        if m.robot == node_name:
            node.on_twist(m.vx, m.vy, m.omega)

    def tool(m: M.RealTool, env: ipc.Envelope) -> None:
        if m.robot == node_name and m.tool in node.tools:
            node.tools[m.tool] = m.on

    module.subscribe(M.RealTwist, twist)
    module.subscribe(M.RealTool, tool)
    module.subscribe(M.TimeProbe, lambda q, env: node.time_reply(q.sent))
    module.subscribe(M.TruthQuery, lambda q, env: node.truth())
    return node


def _triple(text: str, name: str, degrees_last: bool = False) -> tuple[float, float, float]:
    try:
        a, b, c = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{name}: expected three numbers A,B,C, got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in (a, b, c)):
        raise argparse.ArgumentTypeError(f"{name}: expected finite numbers, got {text!r}")
    return (a, b, math.radians(c)) if degrees_last else (a, b, c)


def params_from(args: argparse.Namespace) -> StandInParams:
    return StandInParams(
        start=Pose(*args.start),
        frame=Pose(*args.frame),
        clock_offset_s=args.clock_offset,
        clock_drift=args.clock_drift * 1e-6,
        lag_s=args.lag,
        gain=args.gain,
        bias=args.bias,
        noise=args.noise,
        watchdog_s=args.watchdog,
        seed=args.seed,
        limits=load_kinds()[args.kind] if args.kind else None,
        differential=_drive(args) == "differential",
    )


def _drive(args: argparse.Namespace) -> str:
    """Its drive: ``--drive``, else its kind's (``--kind``), else omni."""
    if args.drive:
        return args.drive
    return load_kinds()[args.kind].drive if args.kind else "omni"


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="simulator.realbot", description=__doc__.splitlines()[0])
    ap.add_argument("--name", required=True, help="the robot's name (its module's, its topics')")
    pose = lambda flag: lambda s: _triple(s, flag, degrees_last=True)  # noqa: E731
    three = lambda flag: lambda s: _triple(s, flag)  # noqa: E731
    ap.add_argument(
        "--start",
        type=pose("--start"),
        default=(0.0, 0.0, 0.0),
        help="where it truly starts, in the station's frame: X,Y,DEG (m, deg)",
    )
    ap.add_argument(
        "--frame",
        type=pose("--frame"),
        default=(0.0, 0.0, 0.0),
        help="its odometry frame's origin in the station's frame: X,Y,DEG",
    )
    ap.add_argument("--clock-offset", type=float, default=0.0, help="its clock's offset (s)")
    ap.add_argument("--clock-drift", type=float, default=0.0, help="its clock's drift (ppm)")
    ap.add_argument("--lag", type=float, default=0.05, help="velocity lag time constant (s)")
    ap.add_argument("--gain", type=three("--gain"), default=(1.0, 1.0, 1.0))
    ap.add_argument(
        "--bias",
        type=three("--bias"),
        default=(0.0, 0.0, 0.0),
        help="added to a nonzero command: m/s, m/s, rad/s",
    )
    ap.add_argument(
        "--noise",
        type=three("--noise"),
        default=(0.001, 0.001, 0.001),
        help="velocity noise, 1 sigma: m/s, m/s, rad/s",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rate", type=float, default=50.0, help="poses per second (Hz)")
    ap.add_argument("--delay", type=float, default=0.005, help="transport delay (s)")
    ap.add_argument(
        "--watchdog", type=float, default=0.25, help="stop when no command came for this long (s)"
    )
    ap.add_argument(
        "--kind",
        default="",
        help="the robot kind it plays (robots.json): commands bounded by its limits",
    )
    ap.add_argument(
        "--drive",
        choices=("omni", "differential"),
        default="",
        help="its kinematics (default: its kind's, else omni): differential does not move sideways",
    )
    ap.add_argument("--mode", choices=("realtime", "lockstep"), default="realtime")
    ap.add_argument("--step", type=float, default=0.02, help="lockstep: the step (s)")
    ap.add_argument("--transport", choices=("bus", "dds"), default="bus")
    ap.add_argument(
        "--publish-truth", action="store_true", help="also publish real.Truth (measurements)"
    )
    add_discovery_arguments(ap, "dds: ")
    RosTopics.add_arguments(ap, "dds: ")
    ap.add_argument("--central", default=None)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        bot = StandIn(params_from(args))
    except KeyError:
        print(f"simulator.realbot: --kind: no robot kind {args.kind!r}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"simulator.realbot: {exc}", file=sys.stderr)
        return 2
    if args.transport == "dds":
        if args.mode == "lockstep":
            print("simulator.realbot: --transport dds runs in realtime only", file=sys.stderr)
            return 2
        from simulator.ros2 import serve_dds

        if args.interface:
            os.environ["SYNDICATE_DDS_INTERFACE"] = args.interface
        try:
            topics = RosTopics.from_args(args)
        except ValueError as exc:
            print(f"simulator.realbot: {exc}", file=sys.stderr)
            return 2
        return serve_dds(
            args.name,
            bot,
            rate_hz=args.rate,
            delay_s=args.delay,
            namespace=args.namespace,
            domain=args.domain,
            topics=topics,
        )
    lock = args.mode == "lockstep"
    bus = ipc.Module(args.name, args.central, clock=ipc.lockstep_clock(lock))
    serve_on_bus(
        args.name,
        bus,
        bot,
        rate_hz=args.rate,
        delay_s=args.delay,
        physics_dt=args.step if lock else PHYSICS_DT,
        publish_truth=args.publish_truth,
    )
    M.answer_ready(bus)
    print(f"simulator.realbot: {args.name} up ({args.mode}, bus)", flush=True)
    return ipc.run(bus)


if __name__ == "__main__":
    sys.exit(main())
