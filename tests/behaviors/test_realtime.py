"""The controller and behaviors on the wall clock (realtime mode), across processes (and
one controller closing a loop in this process, on poses held back)."""

from __future__ import annotations

import math
import time
from collections import deque

import pytest

import ipc
from behaviors import messages as M
from behaviors.commands import hold, move_to, rotate
from behaviors.controller import Controller
from behaviors.plans import LinePlan, Profile
from simulator.geometry import Pose, integrate
from simulator.messages import OwnPose, RobotPose, VelocityCommand
from simulator.model import load_kinds
from tdl import goal
from tests.behaviors.rig import Rig, robot
from tests.conftest import wait_until


@pytest.mark.timeout(60)
def test_a_robot_stops_when_its_goal_is_reached_in_realtime(procs, sock_dir) -> None:
    scenario = {"robots": [robot("r1", "spar-carrier", 0.0, 0.0)]}
    with Rig(procs, sock_dir, scenario, mode="realtime") as rig:
        rig.run(move_then_wait_simple())
        before = next(r for r in rig.world().robots if r.name == "r1")
        rig.run(hold("r1", 1.0))
        after = next(r for r in rig.world().robots if r.name == "r1")
    print(before, after)
    assert math.hypot(before.x - 0.5, before.y - 0.2) < 1e-3
    # A second later it has not moved: the controller's last command was a stop.
    assert math.hypot(after.x - before.x, after.y - before.y) < 1e-9
    assert abs(after.theta - before.theta) < 1e-9


@goal
def move_then_wait_simple(ctx):
    yield move_to("r1", 0.5, 0.2, 0.3)
    yield rotate("r1", 1e-4)


def _follow_line_with_old_poses(procs, sock_dir, ages: tuple[float, ...]) -> list[float]:
    """A controller (a process of its own, as in a run: a thread of this one would be
    starved of the interpreter by the plant's loop, its last twist in force meanwhile)
    drives a robot integrated here over the wall clock, whose poses reach it late: the
    k-th is held ``ages[k % len(ages)]`` s before it is published, with the stamp of when it
    was taken. Returns the robot's distance from its plan (mm) at each pass of this loop
    during the move."""
    import json

    address = f"ipc://{sock_dir}/central"
    central = procs.start("-m", "ipc.central", "--address", address)
    assert central.stdout.readline().startswith("central: listening")
    scenario = sock_dir / "one.json"
    scenario.write_text(json.dumps({"robots": [robot("r1", "spar-carrier", 0.0, 0.0)]}))
    procs.start(
        "-m", "behaviors.layer", "--scenario", str(scenario), "--robot", "r1",
        "--part", "controller", "--mode", "realtime", "--central", address,
    )  # fmt: skip
    kind = load_kinds()["spar-carrier"]
    with ipc.Module("plant", address) as plant:
        twist = [(0.0, 0.0, 0.0)]
        plant.subscribe(VelocityCommand, lambda m, e: twist.__setitem__(0, (m.vx, m.vy, m.omega)))
        states: list[M.GoalStatus] = []
        plant.subscribe(M.GoalStatus, lambda m, e: states.append(m))
        name = ipc.spec_of(M.Goal).name
        assert wait_until(
            lambda: plant.who_handles(name) is not None, 30, lambda: plant.listen(0.01)
        )
        pose, last, k = Pose(0.0, 0.0, 0.0), time.monotonic(), 0
        next_pose, held = last, deque()
        track: list[tuple[float, Pose]] = []

        def drive(goal: M.Goal) -> None:
            nonlocal pose, last, k, next_pose
            plant.publish(goal)
            deadline = time.monotonic() + 20.0
            while time.monotonic() < deadline and not any(
                s.id == goal.id and s.state == "succeeded" for s in states
            ):
                now = time.monotonic()
                pose, last = integrate(pose, *twist[0], now - last), now
                track.append((now, pose))
                if now >= next_pose:
                    taken = OwnPose(
                        0.0, k, RobotPose("r1", pose.x, pose.y, pose.theta), time.time()
                    )
                    held.append((now + ages[k % len(ages)], taken))
                    k, next_pose = k + 1, next_pose + 0.02
                while held and held[0][0] <= now:
                    plant.publish(held.popleft()[1], to="r1.controller")
                # Until the next pose is due (at most 2 ms): a command that comes meanwhile
                # ends the wait at once, and the plant leaves the CPU to the controller.
                due = min(next_pose, held[0][0]) if held else next_pose
                plant.listen(min(0.002, max(0.0, due - time.monotonic())))

        # A short move first, unmeasured: the controller's process has then loaded and run
        # all it needs (a fresh clone compiles each module the first time it is imported,
        # which took it off the CPU mid-move, p90 1.2 to 2.6 mm), as in a run it has.
        drive(M.Goal(1, "r1", "line", dx=0.05, vmax=0.3))
        track.clear()
        drive(M.Goal(2, "r1", "line", dx=0.8, vmax=0.3))
    measured = [s for s in states if s.id == 2]
    assert [s.state for s in measured] == ["active", "succeeded"], states
    # The controller's plan, as it made it: from where the robot stood (still, after the
    # first move) when the goal became active, on the wall clock both processes read.
    begun = measured[0]
    plan, t0 = LinePlan(0.8, 0.0, Profile(0.8, 0.3, kind.max_accel)), begun.time
    start, end = Pose(begun.x, begun.y, begun.theta), plan.profile.duration
    return [p.distance(plan.pose(start, min(t - t0, end))) * 1000 for t, p in track if t >= t0]


@pytest.mark.timeout(90)
def test_a_controller_steers_from_where_its_robot_is_now_however_old_its_pose(
    procs, sock_dir
) -> None:
    # Poses 0 or 12 ms old by turns, as on a loaded machine (the demo's p99 is 6 ms): a
    # controller that steered from the pose as it was would be told, every other step,
    # that its robot is 12 ms of motion (3.6 mm at 0.3 m/s) behind where it is.
    ages = (0.0, 0.012)
    errors = sorted(_follow_line_with_old_poses(procs, sock_dir, ages))
    assert len(errors) > 1000  # the move's 3 s or so, sampled each pass of the loop
    p90 = errors[int(0.9 * len(errors))]
    # 0.04 to 0.06 mm in three runs; steering from the old pose (no prediction), 1.5 to
    # 2.5 mm (the median 0.55 mm against 0.005).
    assert p90 < 0.5, f"p90 distance from the plan {p90:.3f} mm"


def test_the_pose_age_statistics_keep_24_bytes_a_step_and_are_exact(central_thread) -> None:
    """A controller keeps every pose's age for the run's statistics: as doubles (a list of
    tuples took 144 bytes a step: 2.9 MB over the default world's 20,000 steps), and its
    figures are those of the plain sort-everything definition."""
    import random
    import sys

    _, address = central_thread
    with ipc.Module("r1.controller", address) as bus:
        ctl = Controller(bus, "r1", load_kinds()["spar-carrier"], 0.02)
        rng = random.Random(7)
        samples = []
        for _ in range(20_000):
            wait, sender = rng.random() * 2e-3, rng.random() * 1e-3
            age = sender + rng.random() * 5e-3 + wait
            samples.append((age, sender, wait))
            ctl.pose_ages.append(age)
            ctl.pose_sender.append(sender)
            ctl.pose_waits.append(wait)
        stats = ctl.stats()
    held = sum(sys.getsizeof(a) for a in (ctl.pose_ages, ctl.pose_sender, ctl.pose_waits))
    ages = sorted(a * 1000 for a, _, _ in samples)
    waits = sorted(w * 1000 for _, _, w in samples)
    p99 = int(0.99 * len(ages))
    tail = [(s, a - s - w, w) for a, s, w in samples if a * 1000 >= ages[p99]]
    print("held", held, "bytes;", stats)
    assert held < 20_000 * 3 * 8 * 1.2  # doubles, and the arrays' slack
    assert (stats.samples, stats.pose_age_ms_p50, stats.pose_age_ms_p99) == (
        20_000,
        ages[10_000],
        ages[p99],
    )
    assert (stats.pose_age_ms_max, stats.pose_wait_ms_p99) == (ages[-1], waits[p99])
    ms = 1000 / len(tail)
    assert stats.tail_sender_ms == sum(t[0] for t in tail) * ms
    assert stats.tail_controller_ms == sum(t[2] for t in tail) * ms
