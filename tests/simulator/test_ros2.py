"""ROS 2 over DDS, on loopback, across processes: the stand-in as a ROS 2 base, the bridge
that puts it on our bus, and the wire names a ROS 2 node expects."""

from __future__ import annotations

import math
import random
import signal
import time

import pytest

import ipc
from simulator import messages as M
from simulator import ros2
from simulator.tracking import PRESENCE_S, RealLinks
from tests.conftest import wait_until


def test_the_types_and_topics_carry_ros2_names() -> None:
    base = ros2.RosBase("driver", namespace="realbot_1", domain=random.randint(100, 200))
    assert base.commands.topic.name == "rt/realbot_1/cmd_vel"
    assert base.commands.topic.typename == "geometry_msgs::msg::dds_::Twist_"
    assert base.odometry.topic.typename == "nav_msgs::msg::dds_::Odometry_"
    stamped = ros2.RosBase(
        "driver",
        domain=random.randint(100, 200),
        topics=ros2.RosTopics("robot1", "diff_drive_controller/cmd_vel", stamped=True),
    )
    assert stamped.commands.topic.name == "rt/robot1/diff_drive_controller/cmd_vel"
    assert stamped.commands.topic.typename == "geometry_msgs::msg::dds_::TwistStamped_"
    assert ros2.topic_name("odom") == "rt/odom"
    q = ros2.yaw_quaternion(math.radians(120))
    assert ros2.quaternion_yaw(q) == pytest.approx(math.radians(120))
    assert ros2.from_time(ros2.to_time(1765.9999999999)) == pytest.approx(1766.0)
    assert 'NetworkInterface address="127.0.0.1"' in ros2.dds_config()
    assert "<AllowMulticast>false</AllowMulticast>" in ros2.dds_config()
    assert "<AllowMulticast>default</AllowMulticast>" in ros2.dds_config("10.77.0.1")
    assert ros2.dds_config("auto") is None  # Cyclone's own defaults


@pytest.mark.timeout(60)
def test_a_twist_in_and_odometry_out_over_dds_across_processes(procs, central_proc) -> None:
    domain = str(random.randint(100, 200))  # apart from any other run on this machine
    bot = procs.start(
        "-m",
        "simulator.realbot",
        "--name",
        "realbot-1",
        "--transport",
        "dds",
        "--domain",
        domain,
        "--start",
        "1,2,0",
        "--clock-offset",
        "100",
        "--noise",
        "0,0,0",
    )
    assert "up (realtime, dds rt/odom)" in bot.stdout.readline()
    br = procs.start(
        "-m",
        "simulator.ros2",
        "--robot",
        "realbot-1",
        "--domain",
        domain,
        "--central",
        central_proc,
    )
    assert "bridging realbot-1" in br.stdout.readline()
    bus = ipc.Module("tester", central_proc)
    odoms: list[M.RealOdometry] = []
    beats: list[M.RealHeartbeat] = []
    bus.subscribe(M.RealOdometry, lambda m, env: odoms.append(m))
    bus.subscribe(M.RealHeartbeat, lambda m, env: beats.append(m))
    try:
        assert wait_until(lambda: len(odoms) > 5, 15.0, lambda: bus.listen(0.02)), br.stderr
        assert (odoms[-1].x, odoms[-1].y) == pytest.approx((1.0, 2.0), abs=1e-9)
        assert odoms[-1].stamp > 100.0 and beats and beats[-1].robot == "realbot-1"

        def turn() -> None:  # a Twist in: 0.1 rad/s
            bus.publish(M.RealTwist("realbot-1", 0.0, 0.0, 0.1), to="realbot-1")
            bus.listen(0.02)

        # DDS matches the bridge's writer to the robot's reader on its own time (the
        # odometry's way was matched above): the second of turning counts from when the
        # robot first moves, however late that is on a loaded machine.
        assert wait_until(lambda: odoms[-1].theta > 0.0, 15.0, turn), "no Twist reached it"
        moved_at = odoms[-1].theta
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            turn()
        # Then it stops of itself: on for the watchdog's 0.25 s after the last command,
        # as a real base does.
        seen: list[float] = []
        assert wait_until(
            lambda: len(seen) > 25 and seen[-1] == seen[-25],
            10.0,
            lambda: (bus.listen(0.02), seen.append(odoms[-1].theta)),
        ), seen[-30:]
        # Odometry out: it turned in place by about 0.1 rad in the second, and 0.025 more.
        turned = odoms[-1].theta - moved_at
        assert 0.09 < turned < 0.15, turned
        assert (odoms[-1].x, odoms[-1].y) == pytest.approx((1.0, 2.0), abs=1e-6)
    finally:
        bus.close()


def _standin(procs, domain: str, start: str, *topics: str, odom: str = "rt/odom"):
    bot = procs.start(
        "-m", "simulator.realbot", "--name", "realbot-1", "--transport", "dds",
        "--domain", domain, "--start", start, "--noise", "0,0,0", *topics,
    )  # fmt: skip
    assert f"up (realtime, dds {odom})" in bot.stdout.readline()
    return bot


def _bridge(procs, domain: str, central: str, *topics: str):
    br = procs.start(
        "-m", "simulator.ros2", "--robot", "realbot-1", "--domain", domain, "--central", central,
        *topics,
    )  # fmt: skip
    assert "bridging realbot-1" in br.stdout.readline()
    return br


def _turning(central: str):
    """A module on the bus hearing realbot-1's odometry (the list), and a step that tells
    it to turn at 0.2 rad/s."""
    bus = ipc.Module("tester", central)
    odoms: list[M.RealOdometry] = []
    bus.subscribe(M.RealOdometry, lambda m, env: odoms.append(m))

    def turn() -> None:
        bus.publish(M.RealTwist("realbot-1", 0.0, 0.0, 0.2), to="realbot-1")
        bus.listen(0.02)

    return bus, odoms, turn


JAZZY = (
    "--namespace", "robot1", "--cmd-vel", "diff_drive_controller/cmd_vel",
    "--odom", "diff_drive_controller/odom", "--stamped", "--frame-id", "base_footprint",
)  # fmt: skip


@pytest.mark.timeout(60)
def test_a_namespaced_remapped_base_taking_twist_stamped_receives_our_commands(
    procs, central_proc
) -> None:
    """As a Jazzy diff_drive_controller is configured: TwistStamped on
    /robot1/diff_drive_controller/cmd_vel, odometry on /robot1/diff_drive_controller/odom."""
    domain = str(random.randint(100, 200))
    odom = "rt/robot1/diff_drive_controller/odom"
    bot = _standin(procs, domain, "1,2,0", *JAZZY, odom=odom)
    br = _bridge(procs, domain, central_proc, *JAZZY)
    bus, odoms, turn = _turning(central_proc)

    try:
        assert wait_until(lambda: len(odoms) > 5, 15.0, lambda: bus.listen(0.02)), br.stderr
        assert wait_until(lambda: odoms[-1].theta > 0.01, 15.0, turn), "no TwistStamped reached it"
        assert bot.poll() is None and br.poll() is None
    finally:
        bus.close()


@pytest.mark.timeout(120)
def test_the_bridge_and_the_base_each_outlive_the_others_restart(procs, central_proc) -> None:
    """The base restarts under the bridge, then the bridge under the base: DDS hands each
    survivor an invalid sample (no data) when its peer's writer goes away. Each lives on,
    the odometry stops while the base is away (its heartbeats with it: the loss path), and
    comes again, through the same bridge, from the base started anew."""
    domain = str(random.randint(100, 200))
    bot = _standin(procs, domain, "1,2,0")
    br = _bridge(procs, domain, central_proc)
    bus = ipc.Module("tester", central_proc)
    odoms: list[M.RealOdometry] = []
    bus.subscribe(M.RealOdometry, lambda m, env: odoms.append(m))
    links = RealLinks(bus)  # as the simulator hears real robots: lost and found by presence
    try:
        assert wait_until(lambda: len(odoms) > 5, 15.0, lambda: bus.listen(0.02)), br.stderr
        assert (odoms[-1].x, odoms[-1].y) == pytest.approx((1.0, 2.0))
        link = links.links["realbot-1"]
        # Its heartbeats come at their own rate, beside the odometry: on a loaded machine
        # the first had not come with the first six odometries (heard -inf).
        assert wait_until(lambda: link.present(bus.clock.now()), 5.0, lambda: bus.listen(0.02))
        bot.send_signal(signal.SIGINT)  # a clean exit: its writer deleted, the instance disposed
        bot.wait(10)
        heard = len(odoms)
        bus.listen(1.5)
        assert br.poll() is None, "the bridge died with its base"
        stopped = len(odoms)
        bus.listen(0.5)
        assert len(odoms) == stopped >= heard  # nothing while the base is away
        # Lost: the heartbeats stopped with the odometry, so presence ended at most
        # PRESENCE_S after the last beat, within 1 s of the last odometry.
        assert wait_until(lambda: not link.present(bus.clock.now()), 5.0, lambda: bus.listen(0.02))
        assert link.heard + PRESENCE_S - link.received <= 1.0
        bot = _standin(procs, domain, "3,4,0")  # the base again, elsewhere
        assert wait_until(
            lambda: odoms and odoms[-1].x == pytest.approx(3.0), 15.0, lambda: bus.listen(0.02)
        ), "no odometry from the base started anew"
        assert br.poll() is None
        assert wait_until(lambda: link.present(bus.clock.now()), 5.0, lambda: bus.listen(0.02))
        # Now the bridge restarts under the base.
        br.send_signal(signal.SIGINT)
        br.wait(10)
        time.sleep(1.5)
        assert bot.poll() is None, "the base died with its driver"
        odoms.clear()
        br = _bridge(procs, domain, central_proc)
        assert wait_until(lambda: len(odoms) > 5, 15.0, lambda: bus.listen(0.02))
        assert (odoms[-1].x, odoms[-1].y) == pytest.approx((3.0, 4.0))
    finally:
        bus.close()


def test_each_topics_qos_is_set_as_ros2_users_write_it_and_a_bad_one_is_named() -> None:
    topics = ros2.RosTopics(
        cmd_qos="reliable,transient_local,1", odom_qos="best_effort,volatile,20"
    )
    base = ros2.RosBase("driver", domain=random.randint(100, 200), topics=topics)
    cmd, odom = base.commands.get_qos(), base.odometry.get_qos()
    assert cmd[ros2.Policy.Durability] == ros2.Policy.Durability.TransientLocal
    assert cmd[ros2.Policy.History] == ros2.Policy.History.KeepLast(1)
    assert odom[ros2.Policy.Reliability] == ros2.Policy.Reliability.BestEffort
    assert odom[ros2.Policy.History] == ros2.Policy.History.KeepLast(20)
    with pytest.raises(
        ValueError, match=r"cmd_qos: reliability 'sure' \(known: reliable, best_effort\)"
    ):
        ros2.RosTopics(cmd_qos="sure,volatile,10")
    with pytest.raises(ValueError, match=r"odom_qos: depth '0'"):
        ros2.RosTopics(odom_qos="best_effort,volatile,0")


@pytest.mark.timeout(60)
def test_a_pose_source_gives_the_pose_and_the_odometry_the_velocity(procs, central_proc) -> None:
    """Motion capture on ``mocap/realbot_1/pose`` (PoseStamped, the station's frame), the
    base's odometry in a frame of its own (origin at (0.5, -0.3), turned 30 degrees): the
    bus hears the pose from the source, the twist from the odometry."""
    domain = str(random.randint(100, 200))
    source = ("--pose", "mocap/realbot_1/pose")
    bot = procs.start(
        "-m", "simulator.realbot", "--name", "realbot-1", "--transport", "dds",
        "--domain", domain, "--start", "1,2,0", "--frame", "0.5,-0.3,30", "--noise", "0,0,0",
        *source,
    )  # fmt: skip
    assert "up (realtime, dds rt/odom)" in bot.stdout.readline()
    br = _bridge(procs, domain, central_proc, *source)
    bus, odoms, turn = _turning(central_proc)

    try:
        assert wait_until(lambda: len(odoms) > 5, 15.0, lambda: bus.listen(0.02)), br.stderr
        # The station's frame, as the source sees it; its odometry says (1.58, 1.74), -30 deg.
        assert (odoms[-1].x, odoms[-1].y, odoms[-1].theta) == pytest.approx((1.0, 2.0, 0.0))
        assert wait_until(lambda: odoms[-1].omega > 0.1, 15.0, turn), "no twist from odometry"
        assert odoms[-1].theta > 0.0 and (odoms[-1].x, odoms[-1].y) == pytest.approx((1.0, 2.0))
    finally:
        bus.close()
