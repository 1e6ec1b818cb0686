"""A short demo of the bus across real processes: robots publish poses, a leader watches and asks.

``syndicate demo`` runs it until the wing-ladder demo lands. It starts central
and three robot processes, then the leader (this process) subscribes to their
poses with queue length 1 (the paper's latency defense), queries each robot
for its status, and prints a report: messages, pose age, query round trips.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import ipc


@ipc.message("demo.Pose")
class Pose:
    """A robot's pose. x, y in m; theta in rad; t: seconds since the robot started."""

    robot: str
    x: float
    y: float
    theta: float
    t: float


@ipc.message("demo.StatusQuery")
class StatusQuery:
    robot: str


@ipc.message("demo.Status")
class Status:
    robot: str
    poses_sent: int
    uptime_s: float


def run_robot(name: str, index: int, rate_hz: float) -> None:
    """A robot process: drive a circle, publish the pose at ``rate_hz``, answer status queries."""
    bus = ipc.Module(name)
    start = time.monotonic()
    sent = [0]

    def tick(timer: ipc.Timer, now: float) -> None:
        t = now - start
        a = 0.5 * t + index * 2 * math.pi / 3
        bus.publish(Pose(name, 2.0 * math.cos(a), 2.0 * math.sin(a), a + math.pi / 2, t))
        sent[0] += 1

    def status(q: StatusQuery, env: ipc.Envelope) -> Status:
        return Status(name, sent[0], time.monotonic() - start)

    bus.subscribe(StatusQuery, status)
    bus.add_timer(1.0 / rate_hz, tick)
    ipc.run(bus)


def run_demo(seconds: float = 3.0, robots: int = 3, rate_hz: float = 20.0) -> dict:
    """Run the bus demo in child processes and return its report (also printed)."""
    tmp = Path(tempfile.mkdtemp(prefix="syndicate-"))
    address = f"ipc://{tmp}/central"
    env = {**os.environ, ipc.ENV_VAR: address}
    children: list[subprocess.Popen] = []
    try:
        central = subprocess.Popen(
            [sys.executable, "-m", "ipc.central", "--address", address],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        children.append(central)
        print(central.stdout.readline().strip(), flush=True)
        names = [f"robot-{i + 1}" for i in range(robots)]
        for i, n in enumerate(names):
            children.append(
                subprocess.Popen(
                    [sys.executable, "-m", "syndicate.busdemo", n, str(i), str(rate_hz)], env=env
                )
            )
        with ipc.Module("leader", address) as bus:
            ages: list[float] = []
            latest: dict[str, Pose] = {}
            handled: dict[str, int] = dict.fromkeys(names, 0)

            def on_pose(p: Pose, e: ipc.Envelope) -> None:
                latest[p.robot] = p
                ages.append(e.age * 1000)
                handled[p.robot] = handled.get(p.robot, 0) + 1

            bus.subscribe(Pose, on_pose, queue_length=1)
            deadline = time.monotonic() + 10
            # A robot is ready once it publishes (it subscribes to queries before that).
            while not all(n in latest for n in names):
                if time.monotonic() > deadline:
                    missing = sorted(set(names) - set(latest))
                    raise RuntimeError(f"robots {missing} did not start within 10 s")
                bus.listen(0.05)
            print(f"leader: {robots} robots connected; watching for {seconds:.0f} s", flush=True)
            rtts: list[float] = []
            end = time.monotonic() + seconds
            next_print = time.monotonic()
            while time.monotonic() < end:
                for n in names:
                    t0 = time.perf_counter()
                    bus.query(StatusQuery(n), to=n, timeout=2.0)
                    rtts.append((time.perf_counter() - t0) * 1e6)
                bus.listen(0.05)
                if time.monotonic() >= next_print:
                    where = "  ".join(
                        f"{r}: ({p.x:+.2f}, {p.y:+.2f}) m" for r, p in sorted(latest.items())
                    )
                    print(f"  t={seconds - (end - time.monotonic()):4.1f} s  {where}", flush=True)
                    next_print += 0.5
            # Each robot's count, and what was handled of its poses when its answer came:
            # poses it sends after answering may still arrive while the next is asked.
            statuses, seen = [], 0
            for n in names:
                statuses.append(bus.query(StatusQuery(n), to=n, timeout=2.0))
                seen += handled[n]
            report = {
                "robots": robots,
                "pose_rate_hz": rate_hz,
                "poses_sent": sum(s.poses_sent for s in statuses),
                "poses_handled": seen,
                "pose_age_ms_p50": round(statistics.median(ages), 3),
                "pose_age_ms_max": round(max(ages), 3),
                "queries": len(rtts),
                "query_rtt_us_p50": round(statistics.median(rtts), 1),
                "processes": len(children) + 1,
            }
        print("report:", report, flush=True)
        return report
    finally:
        for c in children:
            c.terminate()
        for c in children:
            try:
                c.wait(timeout=5)
            except subprocess.TimeoutExpired:
                c.kill()
                c.wait()
        for f in tmp.iterdir():
            f.unlink()
        tmp.rmdir()


if __name__ == "__main__":
    run_robot(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]))
