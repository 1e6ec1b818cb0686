"""ROS 2's conventions over DDS, with no ROS installation (Cyclone DDS's Python binding).

A real ROS 2 base takes ``geometry_msgs/msg/Twist`` on ``cmd_vel`` and gives
``nav_msgs/msg/Odometry`` on ``odom``; a motion-capture system gives
``geometry_msgs/msg/PoseStamped``. Here are those types as IDL structs with
ROS 2's DDS type names (``geometry_msgs::msg::dds_::Twist_``) and topic names
(``rt/cmd_vel``, under a namespace ``rt/NS/cmd_vel``), with QoS a ROS 2 node
matches: commands reliable, keep last 10 (ROS 2's default profile); odometry
and poses read best effort, which matches a publisher of either reliability.

Two users of it:

- the stand-in's DDS transport (:func:`serve_dds`, ``simulator.realbot
  --transport dds``): it is then a ROS 2 base;
- the driver bridge (``python -m simulator.ros2 --robot NAME``): a bus module
  named after the robot that forwards ``real.Twist`` to ``cmd_vel`` and
  ``odom`` to ``real.Odometry`` (with a heartbeat while odometry flows), so the
  rest of the system speaks to a ROS 2 base as to any real robot.

Discovery stays on loopback unless told otherwise (:func:`dds_config`): no
multicast, the one interface 127.0.0.1, peers on it. ``--interface ADDR`` (or
``$SYNDICATE_DDS_INTERFACE``) widens it to that interface, multicast as Cyclone's
default is; ``--interface auto`` is Cyclone's default itself (no configuration of
ours: the interface Cyclone picks, multicast), as a ROS 2 node with
``rmw_cyclonedds_cpp`` and no settings runs: the way to find one on this host or its
LAN. ``$CYCLONEDDS_URI``, if set, is used as it is. The domain is ``--domain`` or
``$ROS_DOMAIN_ID`` (0).
"""

# No postponed annotations here: Cyclone DDS reads the IDL structs' field types at runtime.
import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, field

import cyclonedds.idl as idl
import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as types
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from simulator.ros2_topics import RosTopics, add_discovery_arguments, parse_qos

# ------------------------------------------------------------------ the types


@dataclass
@annotate.final
class Time(idl.IdlStruct, typename="builtin_interfaces.msg.dds_.Time_"):
    sec: types.int32 = 0
    nanosec: types.uint32 = 0


@dataclass
@annotate.final
class Header(idl.IdlStruct, typename="std_msgs.msg.dds_.Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
@annotate.final
class Vector3(idl.IdlStruct, typename="geometry_msgs.msg.dds_.Vector3_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


@dataclass
@annotate.final
class Point(idl.IdlStruct, typename="geometry_msgs.msg.dds_.Point_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0


@dataclass
@annotate.final
class Quaternion(idl.IdlStruct, typename="geometry_msgs.msg.dds_.Quaternion_"):
    x: types.float64 = 0.0
    y: types.float64 = 0.0
    z: types.float64 = 0.0
    w: types.float64 = 1.0


@dataclass
@annotate.final
class Pose(idl.IdlStruct, typename="geometry_msgs.msg.dds_.Pose_"):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
@annotate.final
class Twist(idl.IdlStruct, typename="geometry_msgs.msg.dds_.Twist_"):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
@annotate.final
class TwistStamped(idl.IdlStruct, typename="geometry_msgs.msg.dds_.TwistStamped_"):
    """What ros2_control's diff_drive_controller takes on ``~/cmd_vel`` from Jazzy on."""

    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
@annotate.final
class PoseWithCovariance(idl.IdlStruct, typename="geometry_msgs.msg.dds_.PoseWithCovariance_"):
    pose: Pose = field(default_factory=Pose)
    covariance: types.array[types.float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
@annotate.final
class TwistWithCovariance(idl.IdlStruct, typename="geometry_msgs.msg.dds_.TwistWithCovariance_"):
    twist: Twist = field(default_factory=Twist)
    covariance: types.array[types.float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
@annotate.final
class Odometry(idl.IdlStruct, typename="nav_msgs.msg.dds_.Odometry_"):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
@annotate.final
class PoseStamped(idl.IdlStruct, typename="geometry_msgs.msg.dds_.PoseStamped_"):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


def to_time(t: float) -> Time:
    sec = math.floor(t)
    ns = round((t - sec) * 1e9)
    if ns >= 1_000_000_000:  # rounding up to the next second
        sec, ns = sec + 1, ns - 1_000_000_000
    return Time(int(sec), ns)


def from_time(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def yaw_quaternion(theta: float) -> Quaternion:
    return Quaternion(0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))


def quaternion_yaw(q: Quaternion) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


# ---------------------------------------------------------- discovery and QoS


def dds_qos(text: str) -> Qos:
    """Cyclone DDS's QoS for ``"reliability,durability,depth"`` (see
    :func:`simulator.ros2_topics.parse_qos`); the defaults: ROS 2's default profile for
    commands (reliable, volatile, 10), its sensor-data one for odometry (best effort, 5)."""
    rel, dur, depth = parse_qos(text)
    reliability = (
        Policy.Reliability.Reliable(duration(milliseconds=100))
        if rel == "reliable"
        else Policy.Reliability.BestEffort
    )
    durability = (
        Policy.Durability.TransientLocal if dur == "transient_local" else Policy.Durability.Volatile
    )
    return Qos(reliability, Policy.History.KeepLast(depth), durability)


COMMAND_QOS = dds_qos(RosTopics().cmd_qos)  # ROS 2's default profile
SENSOR_QOS = dds_qos(RosTopics().odom_qos)  # its sensor-data profile


AUTO = "auto"  # the interface that means Cyclone's own defaults


def dds_config(interface: str | None = None) -> str | None:
    """Cyclone DDS's configuration: discovery and traffic on ``interface`` only (default
    127.0.0.1, or ``$SYNDICATE_DDS_INTERFACE``): on loopback unicast, peers on it; on
    another address multicast as Cyclone's default is. ``"auto"``: None, Cyclone's own
    defaults (a ROS 2 node's)."""
    addr = interface or os.environ.get("SYNDICATE_DDS_INTERFACE", "127.0.0.1")
    if addr == AUTO:
        return None
    loop = addr.startswith("127.")
    return (
        '<CycloneDDS><Domain Id="any"><General>'
        f'<Interfaces><NetworkInterface address="{addr}"/></Interfaces>'
        f"<AllowMulticast>{'false' if loop else 'default'}</AllowMulticast>"
        "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
        "<MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>"
        f'<Peers><Peer Address="{addr if loop else "localhost"}"/></Peers>'
        "</Discovery></Domain></CycloneDDS>"
    )


_DOMAINS: dict[int, Domain] = {}  # configured once per process (Cyclone's way)


def participant(domain: int | None = None, interface: str | None = None) -> DomainParticipant:
    """A participant on ``domain`` (default ``$ROS_DOMAIN_ID`` or 0), on loopback unless
    ``interface`` (or the environment) widens it; ``$CYCLONEDDS_URI`` wins if set."""
    did = int(os.environ.get("ROS_DOMAIN_ID", "0")) if domain is None else domain
    config = dds_config(interface)
    if "CYCLONEDDS_URI" not in os.environ and config is not None and did not in _DOMAINS:
        _DOMAINS[did] = Domain(did, config)
    return DomainParticipant(did)


def topic_name(name: str, namespace: str = "") -> str:
    """ROS 2's DDS topic name: ``rt/`` then the namespace, then the name."""
    ns = namespace.strip("/")
    return f"rt/{ns}/{name}" if ns else f"rt/{name}"


class RosBase:
    """The topics of a ROS 2 base, from either side: ``side="robot"`` reads commands and
    writes odometry; ``side="driver"`` writes commands and reads odometry."""

    def __init__(
        self,
        side: str,
        namespace: str = "",
        domain: int | None = None,
        interface: str | None = None,
        topics: RosTopics | None = None,
    ) -> None:
        if side not in ("robot", "driver"):
            raise ValueError(f"side: 'robot' or 'driver', got {side!r}")
        self.topics = t = topics or RosTopics(namespace)
        self.dp = participant(domain, interface)
        kind = TwistStamped if t.stamped else Twist
        cq, oq = dds_qos(t.cmd_qos), dds_qos(t.odom_qos)
        cmd = Topic(self.dp, topic_name(t.cmd_vel, t.namespace), kind, qos=cq)
        odom = Topic(self.dp, topic_name(t.odom, t.namespace), Odometry, qos=oq)
        self.poses: DataReader | DataWriter | None = None  # the pose source, if any
        if t.pose:
            pq = dds_qos(t.pose_qos)
            pose = Topic(self.dp, topic_name(t.pose, t.namespace), PoseStamped, qos=pq)
            self.poses = (DataWriter if side == "robot" else DataReader)(self.dp, pose, qos=pq)
        if side == "robot":
            self.commands = DataReader(self.dp, cmd, qos=cq)
            self.odometry = DataWriter(self.dp, odom, qos=oq)
        else:
            self.commands = DataWriter(self.dp, cmd, qos=cq)
            self.odometry = DataReader(self.dp, odom, qos=oq)

    def command(self, vx: float, vy: float, omega: float, stamp: float) -> None:
        """Send a body twist (``stamp``: its time, s, for a TwistStamped)."""
        twist = Twist(Vector3(vx, vy, 0.0), Vector3(0.0, 0.0, omega))
        if self.topics.stamped:
            self.commands.write(TwistStamped(Header(to_time(stamp), self.topics.frame_id), twist))
        else:
            self.commands.write(twist)

    @staticmethod
    def twist_of(sample: Twist | TwistStamped) -> tuple[float, float, float]:
        """A command's body twist (vx, vy, omega), whichever its type."""
        t = sample.twist if isinstance(sample, TwistStamped) else sample
        return t.linear.x, t.linear.y, t.angular.z


def valid_samples(reader: DataReader, n: int, invalid: list[int]) -> list:
    """What ``reader`` has (up to ``n``), without its invalid samples, counted in
    ``invalid[0]``: DDS hands one (no data, only the instance's state) when the peer's
    writer goes away (a restart, a lease that ran out) or disposes the instance. Read as
    data, it raised and killed the process; the peer's going shows instead as the data
    stopping (the loss path), and its return as the data coming again."""
    samples = reader.take(N=n)
    valid = [s for s in samples if not isinstance(s, InvalidSample)]
    invalid[0] += len(samples) - len(valid)
    return valid


# --------------------------------------------------------- the stand-in, over DDS


def serve_dds(
    name: str,
    bot,
    rate_hz: float = 50.0,
    delay_s: float = 0.005,
    namespace: str = "",
    domain: int | None = None,
    seconds: float = math.inf,
    topics: RosTopics | None = None,
) -> int:
    """Serve a :class:`simulator.standin.StandIn` as a ROS 2 base (realtime): commands from
    ``cmd_vel``, odometry (its own frame and clock) on ``odom`` at ``rate_hz`` after
    ``delay_s`` (``topics``: as remapped, and the command's type). With a pose source
    (``topics.pose``) it is also a motion-capture system: its true pose, in the station's
    frame, as a PoseStamped (frame ``map``) with each odometry. Returns 0 when interrupted
    or after ``seconds``."""
    base = RosBase("robot", namespace, domain, topics=topics)
    t = base.topics
    print(
        f"simulator.realbot: {name} up (realtime, dds {topic_name(t.odom, t.namespace)})",
        flush=True,
    )
    t0 = last = time.monotonic()
    next_odom = t0
    pending: list[tuple[float, Odometry]] = []
    invalid = [0]  # samples without data: a driver that went away
    try:
        while time.monotonic() - t0 < seconds:
            now = time.monotonic()
            bot.step(now - last)
            last = now
            for cmd in valid_samples(base.commands, 20, invalid):
                bot.command(*base.twist_of(cmd))
            if now >= next_odom:
                next_odom += 1.0 / rate_hz
                p, (vx, vy, w) = bot.odometry(), bot.velocity
                msg = Odometry(
                    Header(to_time(bot.clock()), "odom"),
                    "base_link",
                    PoseWithCovariance(Pose(Point(p.x, p.y, 0.0), yaw_quaternion(p.theta))),
                    TwistWithCovariance(Twist(Vector3(vx, vy, 0.0), Vector3(0.0, 0.0, w))),
                )
                pending.append((now + delay_s, msg))
                if base.poses is not None:
                    q = bot.true_pose
                    seen = Pose(Point(q.x, q.y, 0.0), yaw_quaternion(q.theta))
                    mocap = PoseStamped(Header(msg.header.stamp, "map"), seen)
                    pending.append((now + delay_s, mocap))
            while pending and pending[0][0] <= now:
                sample = pending.pop(0)[1]
                (base.poses if isinstance(sample, PoseStamped) else base.odometry).write(sample)
            time.sleep(0.002)
    except KeyboardInterrupt:
        pass
    return 0


# ----------------------------------------------------------- the driver bridge

BRIDGE_DEADLINE_S = 0.1  # s: a moving twist older than this is taken back (a stop)


def bridge(
    robot: str,
    namespace: str = "",
    domain: int | None = None,
    central=None,
    limits=None,
    deadline_s: float = BRIDGE_DEADLINE_S,
    topics: RosTopics | None = None,
) -> int:
    """The bus side of a ROS 2 base: ``real.Twist`` to ``cmd_vel``, ``odom`` to
    ``real.Odometry``, a heartbeat while odometry flows (realtime).

    Every twist is bounded by ``limits`` (a robot kind) if given (:func:`simulator.guard.
    bound`); one that is refused is not sent. When no twist came for ``deadline_s`` after a
    moving one, the base is told to stop: a bus that stalls leaves no command in force."""
    import ipc
    from simulator import messages as M
    from simulator.guard import bound

    base = RosBase("driver", namespace, domain, topics=topics)
    bus = ipc.Module(robot, central)
    last_stamp = [math.nan]
    moving_since = [math.nan]  # when the last moving twist was sent (monotonic s)

    def send(vx: float, vy: float, omega: float) -> None:
        base.command(vx, vy, omega, time.time())
        moving_since[0] = time.monotonic() if (vx or vy or omega) else math.nan

    def twist(m: M.RealTwist, env: ipc.Envelope) -> None:
        if m.robot != robot:
            return
        t: tuple[float, float, float] | None = (m.vx, m.vy, m.omega)
        if limits is not None:
            t, _ = bound((m.vx, m.vy, m.omega), limits)
        if t is not None:
            send(*t)

    def watchdog(timer, now) -> None:
        if time.monotonic() - moving_since[0] > deadline_s:  # nan: still, nothing to do
            send(0.0, 0.0, 0.0)

    bus.add_timer(deadline_s / 3, watchdog)

    invalid = [0]  # samples without data: a base that went away
    twist_now = [Vector3(), Vector3()]  # the odometry's latest body twist (linear, angular)

    def publish(p: Pose, stamp: Time) -> None:
        last_stamp[0] = from_time(stamp)
        (lin, ang), yaw = twist_now, quaternion_yaw(p.orientation)
        bus.publish(
            M.RealOdometry(
                robot, p.position.x, p.position.y, yaw, lin.x, lin.y, ang.z, last_stamp[0]
            )
        )

    def poll(timer, now) -> None:
        for o in valid_samples(base.odometry, 50, invalid):
            twist_now[:] = [o.twist.twist.linear, o.twist.twist.angular]
            if base.poses is None:  # the pose from the odometry
                publish(o.pose.pose, o.header.stamp)
        if base.poses is not None:  # the pose from its source, the velocity from odometry
            for s in valid_samples(base.poses, 50, invalid):
                publish(s.pose, s.header.stamp)

    def heartbeat(timer, now) -> None:
        if not math.isnan(last_stamp[0]):
            bus.publish(M.RealHeartbeat(robot, last_stamp[0], "ok"))
            last_stamp[0] = math.nan  # the next beat only if odometry keeps coming

    bus.subscribe(M.RealTwist, twist)
    bus.add_timer(0.002, poll)
    bus.add_timer(0.1, heartbeat)
    M.answer_ready(bus)
    t = base.topics
    source = f" (poses from {topic_name(t.pose, t.namespace)})" if t.pose else ""
    print(
        f"simulator.ros2: bridging {robot} to {topic_name(t.odom, t.namespace)}{source}",
        flush=True,
    )
    return ipc.run(bus)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="simulator.ros2", description="A ROS 2 base on the bus.")
    ap.add_argument("--robot", required=True, help="the real robot's name on the bus")
    RosTopics.add_arguments(ap)
    add_discovery_arguments(ap)
    ap.add_argument("--kind", default="", help="its robot kind: twists bounded by its limits")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    if args.interface:
        os.environ["SYNDICATE_DDS_INTERFACE"] = args.interface
    limits = None
    if args.kind:
        from simulator.model import load_kinds

        kinds = load_kinds()
        if args.kind not in kinds:
            print(f"simulator.ros2: --kind: no robot kind {args.kind!r}", file=sys.stderr)
            return 2
        limits = kinds[args.kind]
    try:
        topics = RosTopics.from_args(args)
    except ValueError as exc:
        print(f"simulator.ros2: {exc}", file=sys.stderr)
        return 2
    return bridge(args.robot, args.namespace, args.domain, args.central, limits, topics=topics)


if __name__ == "__main__":
    sys.exit(main())
