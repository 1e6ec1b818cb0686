"""Our ROS 2 message types against ROS 2's own definitions, as the ``rosbags`` package's
type stores for Humble and Jazzy hold them (a serializer that is not ours): the same CDR
bytes, and the same values read back either way, for every type the bridge speaks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from simulator import ros2

STORES = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY}


def _ros_name(ours: type) -> str:
    """``geometry_msgs.msg.dds_.Twist_`` -> ``geometry_msgs/msg/Twist``."""
    package, msg, _, name = ours.__idl_typename__.split(".")
    return f"{package}/{msg}/{name.rstrip('_')}"


def _to_rosbags(store, value):
    """Our message as rosbags builds it, field by field, from ROS 2's definition."""
    if dataclasses.is_dataclass(value):
        cls = store.types[_ros_name(type(value))]
        return cls(
            **{
                f.name: _to_rosbags(store, getattr(value, f.name))
                for f in dataclasses.fields(value)
            }
        )
    if isinstance(value, list):
        return np.array(value, dtype=np.float64)
    return value


def _same(ours, theirs) -> bool:
    """Whether rosbags' message holds our message's values, field by field."""
    if dataclasses.is_dataclass(ours):
        return all(
            _same(getattr(ours, f.name), getattr(theirs, f.name)) for f in dataclasses.fields(ours)
        )
    if isinstance(ours, list):
        return list(theirs) == ours
    return ours == theirs


def _header() -> ros2.Header:
    return ros2.Header(ros2.to_time(1765.25), "odom")


def _pose() -> ros2.Pose:
    return ros2.Pose(ros2.Point(1.5, -2.25, 0.0), ros2.yaw_quaternion(math.radians(30)))


def _twist() -> ros2.Twist:
    return ros2.Twist(ros2.Vector3(0.1, -0.2, 0.0), ros2.Vector3(0.0, 0.0, 0.3))


MESSAGES = {
    "Twist": _twist,
    "TwistStamped": lambda: ros2.TwistStamped(
        ros2.Header(ros2.to_time(12.5), "base_link"), _twist()
    ),
    "PoseStamped": lambda: ros2.PoseStamped(_header(), _pose()),
    "Odometry": lambda: ros2.Odometry(
        _header(),
        "base_link",
        ros2.PoseWithCovariance(_pose(), [float(i) for i in range(36)]),
        ros2.TwistWithCovariance(_twist(), [0.5 * i for i in range(36)]),
    ),
}


@pytest.mark.parametrize("distro", sorted(STORES))
@pytest.mark.parametrize("kind", sorted(MESSAGES))
def test_our_types_are_ros2s_on_the_wire(distro: str, kind: str) -> None:
    store = get_typestore(STORES[distro])
    ours = MESSAGES[kind]()
    name = _ros_name(type(ours))
    assert name == {"Odometry": "nav_msgs/msg/Odometry"}.get(kind, f"geometry_msgs/msg/{kind}")
    theirs = _to_rosbags(store, ours)
    their_bytes = bytes(store.serialize_cdr(theirs, name))
    our_bytes = ours.serialize()
    assert our_bytes[:4] == b"\x00\x01\x00\x00"  # XCDR1, little-endian: ROS 2's
    assert our_bytes == their_bytes
    # Read back across: rosbags reads ours, we read theirs, the values as they were.
    assert _same(ours, store.deserialize_cdr(our_bytes, name))
    assert type(ours).deserialize(their_bytes) == ours
