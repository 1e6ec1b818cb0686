"""Hybrid benchmark: a simulated robot tracking the physical-robot stand-in, in realtime.

- Two spar-carriers hold a 2 m spar; one of them is switched to the stand-in
  (its own frame, clock, lag, noise and transport delay, the defaults), then
  the group translates 1 m and rotates 60 degrees about a point. Measured:
  the switch's jump; the tracking error (the simulated robot's pose in each
  published Poses message against the stand-in's true pose at that instant,
  interpolated from its truth stream), p50 and p99; the formation deviation
  of the group (the simulator's: the largest change of the holders' distance).
- A ROS 2 base restarted under the bridge (the stand-in over DDS), three times by a clean
  exit and three times killed: how long from its coming back up (its process has made
  its participant and writers) to the bus having it present again (``RealLinks``, as the
  simulator hears real robots), the worst of the six, beside the first discovery (from
  the base up to its presence, a bridge started meanwhile), and how soon it was lost.
- A differential-drive base (the stand-in as one: ``diff-drive``, robots.json) driven
  through five taxi-cab moves, which its plans make turns in place and lines along its
  heading, in realtime: how far its true pose strays from the planned path (the
  polyline through the moves' points: the distance to it, which a turn in place, done
  exactly, keeps at 0), p99, and its end errors, beside an omnidirectional stand-in on
  the same moves (``omni_tracking_mm_p99``).
- Round trips, side by side in the same run: a bus query to another process
  (the stand-in answers a time probe) against a DDS round trip on loopback to
  an echo process (ROS 2's Twist type, rt/ topics).

The last line of output is a JSON object with ``hybrid_tracking_mm_p99``,
``hybrid_tracking_mm_p50``, ``hybrid_formation_deviation_mm``, ``switch_jump_mm``,
``dds_rtt_us_p50``, ``bus_rtt_us_p50``, ``peer_restart_recover_s``, ``peer_first_found_s``,
``peer_lost_s`` (the longest from a base's last odometry to its loss),
``diffdrive_tracking_mm_p99``, ``diffdrive_end_error_mm_max``, ``omni_tracking_mm_p99``.
Run: ``python benchmarks/hybrid.py`` (about three minutes).
"""

from __future__ import annotations

import bisect
import json
import math
import os
import random
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from shapely.geometry import LineString, Point

from behaviors import grab, group_rotate, group_translate, move_to
from benchmarks.stats import percentile
from simulator import messages as M
from simulator.geometry import Pose
from syndicate.hybrid import switch_to_real
from syndicate.launcher import Stack
from tdl import goal

FRAME = (5.0, -3.0, 30.0)  # the stand-in's odometry frame in the station's (m, m, deg)
SCENARIO = {
    "robots": [
        {"name": "c1", "kind": "spar-carrier", "pose": {"x_m": 2.0, "y_m": 0.655, "theta_deg": 90}},
        {"name": "c2", "kind": "spar-carrier", "pose": {"x_m": 3.5, "y_m": 0.655, "theta_deg": 90}},
    ],
    "parts": [
        {
            "name": "spar",
            "kind": "spar",
            "shapes": [{"box": {"center_m": [0, 0], "size_m": [2.0, 0.08]}}],
            "pose": {"x_m": 2.75, "y_m": 1.0, "theta_deg": 0},
        }
    ],
    "settings": {"pose_rate_hz": 50.0},
}


@goal
def carry(ctx):
    yield grab("c2", "spar")
    yield grab("c1", "spar")
    yield group_translate(["c1", "c2"], 1.0, 0.5)
    yield group_rotate(["c1", "c2"], 4.0, 2.0, math.radians(60))


# The moves of the differential base: around a square and back across it, the last leg
# behind it (it backs up: a smaller turn than facing it).
START = (1.0, 1.0, 0.0)
MOVES = [(2.5, 1.0, 0.0), (2.5, 2.5, 90.0), (1.0, 2.5, 180.0), (1.0, 1.0, -90.0), (2.0, 1.8, 0.0)]


@goal
def moves(ctx, robot: str):
    out = []
    for x, y, deg in MOVES:
        out.append((yield move_to(robot, x, y, math.radians(deg))))
    return out


def path_tracking(kind: str) -> dict:
    """A base of ``kind`` on the stand-in, realtime: its true pose against the planned path
    through :data:`MOVES` (mm), and each move's end error (the controller's, mm)."""
    x0, y0, deg0 = START
    scenario = {
        "robots": [{"name": "d1", "kind": kind, "pose": {"x_m": x0, "y_m": y0, "theta_deg": deg0}}],
        "settings": {"pose_rate_hz": 50.0},
    }
    drive = "differential" if kind == "diff-drive" else "omni"
    with _with_stand_in(scenario, "d1") as stack:
        truths: list[M.Truth] = []
        stack.bus.subscribe(M.Truth, lambda m, e: truths.append(m))
        stack.start()
        x, y, deg = FRAME
        t = Pose(x, y, math.radians(deg))
        stack.run(switch_to_real("d1", "realbot-1", t, drive=drive))
        mark = len(truths)
        root = stack.run(moves("d1"))
    path = LineString([(x0, y0), *((mx, my) for mx, my, _ in MOVES)])
    errors = [path.distance(Point(m.x, m.y)) * 1000 for m in truths[mark:]]
    return {
        "p99": round(percentile(errors, 0.99), 3),
        "p50": round(percentile(errors, 0.5), 3),
        "end_max": round(max(r.error_m for r in root.result) * 1000, 3),
        "samples": len(errors),
    }


def _with_stand_in(scenario: dict, robot: str) -> Stack:
    """A realtime stack of ``scenario`` whose ``robot`` a stand-in (``realbot-1``, publishing
    its truth) can play."""
    return Stack(
        scenario,
        mode="realtime",
        executives=True,
        leader=False,
        client="bench",
        real=(f"{robot}=realbot-1",),
        real_frame=FRAME,
        real_options=("--publish-truth", "--seed", "3"),
    )


def tracking() -> dict:
    with _with_stand_in(SCENARIO, "c1") as stack:
        truths: list[M.Truth] = []
        poses: list[M.Poses] = []
        stack.bus.subscribe(M.Truth, lambda m, e: truths.append(m))
        stack.bus.subscribe(M.Poses, lambda m, e: poses.append(m))
        stack.start()
        x, y, deg = FRAME
        switched = stack.run(switch_to_real("c1", "realbot-1", Pose(x, y, math.radians(deg))))
        jump = switched.result.jump_m
        mark = len(poses)
        stack.run(carry())
        state = stack.world()
        # The bus round trip to another process, side by side with DDS below.
        bus_rtt = []
        for _ in range(300):
            t0 = time.perf_counter()
            stack.bus.query(M.TimeProbe(0.0), to="realbot-1")
            bus_rtt.append((time.perf_counter() - t0) * 1e6)
    stamps = [t.stamp for t in truths]
    errors = []
    for p in poses[mark:]:
        i = bisect.bisect_left(stamps, p.stamp)
        if i == 0 or i >= len(stamps):
            continue
        a, b = truths[i - 1], truths[i]
        f = (p.stamp - a.stamp) / (b.stamp - a.stamp) if b.stamp > a.stamp else 0.0
        tx, ty = a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)
        me = next(r for r in p.robots if r.name == "c1")
        errors.append(math.hypot(me.x - tx, me.y - ty) * 1000)
    return {
        "hybrid_tracking_mm_p50": round(percentile(errors, 0.5), 3),
        "hybrid_tracking_mm_p99": round(percentile(errors, 0.99), 3),
        "hybrid_formation_deviation_mm": round(state.max_formation_deviation * 1000, 3),
        "switch_jump_mm": round(jump * 1000, 3),
        "bus_rtt_us_p50": round(percentile(bus_rtt, 0.5), 1),
        "tracking_samples": len(errors),
    }


def dds_echo(domain: int) -> None:
    from simulator import ros2

    dp = ros2.participant(domain)
    ping = ros2.Topic(dp, "rt/bench_ping", ros2.Twist, qos=ros2.COMMAND_QOS)
    pong = ros2.Topic(dp, "rt/bench_pong", ros2.Twist, qos=ros2.COMMAND_QOS)
    reader = ros2.DataReader(dp, ping, qos=ros2.COMMAND_QOS)
    writer = ros2.DataWriter(dp, pong, qos=ros2.COMMAND_QOS)
    print("echo up", flush=True)
    end = time.monotonic() + 60
    while time.monotonic() < end:
        for m in reader.take(N=10):
            writer.write(m)
            if m.angular.z < 0:
                return
        time.sleep(0.00005)


def dds_rtt(n: int = 300) -> float:
    from simulator import ros2

    domain = random.randint(100, 200)
    echo = subprocess.Popen(
        [sys.executable, __file__, "--dds-echo", str(domain)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert "echo up" in echo.stdout.readline()
        dp = ros2.participant(domain)
        ping = ros2.Topic(dp, "rt/bench_ping", ros2.Twist, qos=ros2.COMMAND_QOS)
        pong = ros2.Topic(dp, "rt/bench_pong", ros2.Twist, qos=ros2.COMMAND_QOS)
        writer = ros2.DataWriter(dp, ping, qos=ros2.COMMAND_QOS)
        reader = ros2.DataReader(dp, pong, qos=ros2.COMMAND_QOS)
        deadline = time.monotonic() + 10
        while not reader.take(N=10):  # discovery: until an echo comes back
            writer.write(ros2.Twist())
            time.sleep(0.05)
            if time.monotonic() > deadline:
                raise TimeoutError("no DDS echo within 10 s")
        out = []
        for i in range(n):
            t0 = time.perf_counter()
            writer.write(ros2.Twist(ros2.Vector3(float(i), 0.0, 0.0)))
            while True:
                got = reader.take(N=10)
                if any(m.linear.x == float(i) for m in got):
                    break
            out.append((time.perf_counter() - t0) * 1e6)
        writer.write(ros2.Twist(angular=ros2.Vector3(0.0, 0.0, -1.0)))
        return percentile(out, 0.5)
    finally:
        echo.wait(timeout=10) if echo.poll() is None else None
        if echo.poll() is None:
            echo.kill()


def _standin(domain: int, env: dict, start: str) -> tuple[subprocess.Popen, float]:
    """The stand-in as a ROS 2 base, and when it was up (monotonic s)."""
    bot = subprocess.Popen(
        [sys.executable, "-m", "simulator.realbot", "--name", "realbot-1", "--transport", "dds",
         "--domain", str(domain), "--start", start, "--noise", "0,0,0"],
        stdout=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    assert "up (realtime, dds" in bot.stdout.readline()
    return bot, time.monotonic()


def restarts(each: int = 3) -> dict:
    """The base restarted ``each`` times cleanly and ``each`` times killed under one bridge."""
    import signal
    import tempfile

    import ipc
    from simulator.tracking import RealLinks

    domain = random.randint(100, 200)
    env = {**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(__file__)) or "."}
    with tempfile.TemporaryDirectory(prefix="syn-", dir="/tmp") as d:
        address = f"ipc://{d}/central"
        procs = [subprocess.Popen([sys.executable, "-m", "ipc.central", "--address", address],
                                  stdout=subprocess.PIPE, text=True, env=env)]  # fmt: skip
        bot: subprocess.Popen | None = None
        try:
            assert procs[0].stdout.readline().startswith("central: listening")
            bus = ipc.Module("bench", address)
            links = RealLinks(bus)

            def until(cond, limit: float = 20.0) -> float:
                end = time.monotonic() + limit
                while not cond():
                    bus.listen(0.005)
                    if time.monotonic() > end:
                        raise TimeoutError("the base was not found again")
                return time.monotonic()

            def present() -> bool:
                link = links.links.get("realbot-1")
                return link is not None and link.present(bus.clock.now())

            bot, up = _standin(domain, env, "1,2,0")
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "simulator.ros2", "--robot", "realbot-1", "--domain",
                 str(domain), "--central", address], stdout=subprocess.PIPE, text=True, env=env,
            ))  # fmt: skip
            assert "bridging" in procs[-1].stdout.readline()
            first = until(present) - up
            recover, lost = [], []
            hung = 0  # clean exits that had not ended 10 s after SIGINT (then killed)
            for how in [signal.SIGINT] * each + [signal.SIGKILL] * each:
                bot.send_signal(how)
                went_on = False
                try:
                    bot.wait(10)
                except subprocess.TimeoutExpired:  # seen in some runs: not left behind
                    hung, went_on = hung + 1, True
                    bot.kill()
                    bot.wait(10)
                link = links.links["realbot-1"]
                until(lambda: not present())
                if not went_on:  # one that hung went on publishing until killed
                    lost.append(bus.clock.now() - link.received)
                bot, up = _standin(domain, env, "1,2,0")
                recover.append(until(present) - up)
            bus.close()
        finally:
            for p in [*([bot] if bot is not None else []), *reversed(procs)]:
                p.terminate()  # the base, the bridge, then central
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(10)
    return {
        "peer_restart_recover_s": round(max(recover), 3),
        "peer_first_found_s": round(first, 3),
        "peer_lost_s": round(max(lost), 3),
        "peer_clean_exit_hung": hung,
    }


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--dds-echo":
        dds_echo(int(sys.argv[2]))
        return
    print("tracking the stand-in through a group carry (realtime)...", flush=True)
    result = tracking()
    print("a differential base, then an omnidirectional one, along five moves...", flush=True)
    diff, omni = path_tracking("diff-drive"), path_tracking("rib-carrier")
    result["diffdrive_tracking_mm_p99"] = diff["p99"]
    result["diffdrive_tracking_mm_p50"] = diff["p50"]
    result["diffdrive_end_error_mm_max"] = diff["end_max"]
    result["omni_tracking_mm_p99"] = omni["p99"]
    print(
        f"off the planned path: differential p50 {diff['p50']} mm, p99 {diff['p99']} mm "
        f"({diff['samples']} poses), ends within {diff['end_max']} mm; omnidirectional "
        f"p99 {omni['p99']} mm, ends within {omni['end_max']} mm",
        flush=True,
    )
    print("DDS round trips on loopback...", flush=True)
    result["dds_rtt_us_p50"] = round(dds_rtt(), 1)
    print("a ROS 2 base restarted under the bridge, six times...", flush=True)
    result |= restarts()
    print(
        f"tracking error p50 {result['hybrid_tracking_mm_p50']} mm, p99 "
        f"{result['hybrid_tracking_mm_p99']} mm over {result['tracking_samples']} poses; "
        f"formation deviation {result['hybrid_formation_deviation_mm']} mm; switch jump "
        f"{result['switch_jump_mm']} mm; round trip: bus {result['bus_rtt_us_p50']} us, "
        f"DDS {result['dds_rtt_us_p50']} us; a restarted base present again within "
        f"{result['peer_restart_recover_s']} s (a new bridge finds one in "
        f"{result['peer_first_found_s']} s), lost within {result['peer_lost_s']} s"
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
