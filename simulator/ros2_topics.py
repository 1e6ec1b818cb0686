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
    takes from Jazzy on (on Humble, a plain Twist on ``~/cmd_vel_unstamped``)."""

    namespace: str = ""
    cmd_vel: str = "cmd_vel"
    odom: str = "odom"
    stamped: bool = False
    frame_id: str = "base_link"

    @staticmethod
    def add_arguments(ap: argparse.ArgumentParser, prefix: str = "") -> None:
        """The command line's options for these (``prefix``: a note in each help)."""
        ap.add_argument("--namespace", default="", help=f"{prefix}its ROS 2 namespace")
        ap.add_argument("--cmd-vel", default="cmd_vel", help=f"{prefix}the command topic")
        ap.add_argument("--odom", default="odom", help=f"{prefix}the odometry topic")
        ap.add_argument("--stamped", action="store_true", help=f"{prefix}commands as TwistStamped")
        ap.add_argument("--frame-id", default="base_link", help=f"{prefix}a TwistStamped's frame")

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> RosTopics:
        return cls(args.namespace, args.cmd_vel, args.odom, args.stamped, args.frame_id)
