"""A ROS 2 base as a user's node is on the wire, with Cyclone DDS's own defaults.

No configuration of ours: ``$CYCLONEDDS_URI`` is cleared and no ``Domain`` is made, so the
participant discovers as a ROS 2 node with ``rmw_cyclonedds_cpp`` and no settings does
(multicast, on the interface Cyclone picks, a participant index of none). It writes
``nav_msgs/Odometry`` on ``rt/odom`` at 20 Hz, its pose at (``--x``, ``--y``), and prints
each ``geometry_msgs/Twist`` it reads on ``rt/cmd_vel`` as ``twist VX VY WZ``.

Run: ``python -m tests.simulator.dds_peer --domain D [--x X --y Y] [--seconds S]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

# The IDL types only (their bytes are ROS 2's: tests/simulator/test_ros2_interop.py); none
# of ros2's participant or configuration code runs here.
from simulator.ros2 import (
    COMMAND_QOS,
    SENSOR_QOS,
    Header,
    Odometry,
    Point,
    Pose,
    PoseWithCovariance,
    Twist,
    to_time,
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="dds_peer")
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--x", type=float, default=1.0)
    ap.add_argument("--y", type=float, default=2.0)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args(argv)
    os.environ.pop("CYCLONEDDS_URI", None)  # read when the first participant is made
    dp = DomainParticipant(args.domain)
    cmd = DataReader(dp, Topic(dp, "rt/cmd_vel", Twist, qos=COMMAND_QOS), qos=COMMAND_QOS)
    odom = DataWriter(dp, Topic(dp, "rt/odom", Odometry, qos=SENSOR_QOS), qos=SENSOR_QOS)
    print("dds_peer: up", flush=True)
    t0 = time.monotonic()
    next_odom = t0
    while time.monotonic() - t0 < args.seconds:
        for s in cmd.take(N=20):
            if not isinstance(s, InvalidSample):
                print(f"twist {s.linear.x} {s.linear.y} {s.angular.z}", flush=True)
        if time.monotonic() >= next_odom:
            next_odom += 0.05
            pose = Pose(Point(args.x, args.y, 0.0))
            stamp = Header(to_time(time.time()), "odom")
            odom.write(Odometry(stamp, "base_link", PoseWithCovariance(pose)))
        time.sleep(0.005)
    return 0


if __name__ == "__main__":
    sys.exit(main())
