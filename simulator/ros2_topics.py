"""How a ROS 2 base is reached (its namespace, topics and command type), apart from
:mod:`simulator.ros2` so that the command lines can declare it without Cyclone DDS."""

from __future__ import annotations

import argparse
from dataclasses import dataclass


@dataclass(frozen=True)
class RosTopics:
    """How a ROS 2 base is reached: its namespace, its command and odometry topics (as
    remapped: ``diff_drive_controller/cmd_vel``), and the command's type: ``Twist``, or
    ``TwistStamped`` (``stamped``) with ``frame_id``, as ros2_control's diff_drive_controller
    takes from Jazzy on (on Humble, a plain Twist on ``~/cmd_vel_unstamped``).

    ``pose``: an optional pose source, ``geometry_msgs/PoseStamped`` on that topic (motion
    capture, a localisation node): when given, the robot's pose is taken from it instead of
    from its odometry (which still gives the velocity), for the frame fit and the
    tracking alike."""

    namespace: str = ""
    cmd_vel: str = "cmd_vel"
    odom: str = "odom"
    stamped: bool = False
    frame_id: str = "base_link"
    # Each topic's QoS as "reliability,durability,depth": ROS 2's default profile for the
    # commands, its sensor-data profile for the odometry (what a base publishes it with).
    cmd_qos: str = "reliable,volatile,10"
    odom_qos: str = "best_effort,volatile,5"
    pose: str = ""
    pose_qos: str = "best_effort,volatile,5"

    def __post_init__(self) -> None:
        for name in ("cmd_qos", "odom_qos", "pose_qos"):
            parse_qos(getattr(self, name), name)

    @staticmethod
    def add_arguments(ap: argparse.ArgumentParser, prefix: str = "") -> None:
        """The command line's options for these (``prefix``: a note in each help)."""
        ap.add_argument("--namespace", default="", help=f"{prefix}its ROS 2 namespace")
        ap.add_argument("--cmd-vel", default="cmd_vel", help=f"{prefix}the command topic")
        ap.add_argument("--odom", default="odom", help=f"{prefix}the odometry topic")
        ap.add_argument("--stamped", action="store_true", help=f"{prefix}commands as TwistStamped")
        ap.add_argument("--frame-id", default="base_link", help=f"{prefix}a TwistStamped's frame")
        ap.add_argument(
            "--pose",
            default="",
            help=f"{prefix}a PoseStamped topic to take the pose from (motion capture)",
        )
        qos = (
            ("cmd", "reliable,volatile,10"),
            ("odom", "best_effort,volatile,5"),
            ("pose", "best_effort,volatile,5"),
        )
        for topic, default in qos:
            ap.add_argument(
                f"--{topic}-qos",
                default=default,
                help=f"{prefix}the {topic} topic's QoS: RELIABILITY,DURABILITY,DEPTH",
            )

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RosTopics:
        """From the options of :meth:`add_arguments` (ValueError: a QoS that is not one)."""
        return cls(
            args.namespace,
            args.cmd_vel,
            args.odom,
            args.stamped,
            args.frame_id,
            args.cmd_qos,
            args.odom_qos,
            args.pose,
            args.pose_qos,
        )


def add_discovery_arguments(ap: argparse.ArgumentParser, prefix: str = "") -> None:
    """The command line's options for how DDS finds the base: its domain and the interface
    (see :func:`simulator.ros2.dds_config`)."""
    ap.add_argument("--domain", type=int, default=None, help=f"{prefix}the domain ($ROS_DOMAIN_ID)")
    ap.add_argument(
        "--interface",
        default=None,
        help=f"{prefix}discovery on this address (multicast), or 'auto': Cyclone's defaults, "
        "as a ROS 2 node has them (default: loopback only)",
    )


RELIABILITY = ("reliable", "best_effort")
DURABILITY = ("volatile", "transient_local")


def parse_qos(text: str, what: str = "qos") -> tuple[str, str, int]:
    """``"reliable,volatile,10"`` as (reliability, durability, depth).

    Raises:
        ValueError: not three fields, an unknown reliability or durability, or a depth
            that is not a whole number from 1 to 10,000 (naming ``what`` and the choices).
    """
    parts = [p.strip().lower() for p in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"{what}: expected RELIABILITY,DURABILITY,DEPTH, got {text!r}")
    rel, dur, depth = parts
    if rel not in RELIABILITY:
        raise ValueError(f"{what}: reliability {rel!r} (known: {', '.join(RELIABILITY)})")
    if dur not in DURABILITY:
        raise ValueError(f"{what}: durability {dur!r} (known: {', '.join(DURABILITY)})")
    if not depth.isdigit() or not 1 <= int(depth) <= 10_000:
        raise ValueError(f"{what}: depth {depth!r} (a whole number from 1 to 10,000)")
    return rel, dur, int(depth)
