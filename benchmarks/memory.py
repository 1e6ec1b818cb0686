"""Memory benchmark: the resident size of each process type of the 23-process demo.

The whole lockstep assembly runs as 23 processes; every process's resident set is
sampled from ``/proc`` while it runs, and its peak (``VmHWM``) read just before the
run ends. Side by side, in the same run: the floor, a bare Python process that has
imported pyzmq and msgpack and opened a socket (what any process on our bus must
hold), so the figures read as so much above the floor.

Process types: central, simulator, leader, a robot's executive, behaviors and
controller (the worst robot of each kind of process is reported).

The last line of output is a JSON object: ``<type>_rss_mb`` for each type,
``floor_rss_mb``, ``robot_process_rss_mb`` (the largest of a robot's executive,
behaviors and controller; target: at most 30), ``robot_over_floor``.
Run: ``python benchmarks/memory.py`` (about two minutes).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from syndicate.launcher import Stack
from syndicate.messages import Report
from syndicate.world import load_world

FLOOR = (
    "import zmq, msgpack, time; s = zmq.Context().socket(zmq.DEALER); "
    "print('up', flush=True); time.sleep(30)"
)


def peak_mb(pid: int) -> float:
    """A process's peak resident set (VmHWM), MB; 0 if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def kind_of(name: str) -> str:
    if name in ("central", "simulator", "leader"):
        return name
    if name.endswith(".controller"):
        return "controller"
    if name.endswith(".behaviors"):
        return "behaviors"
    if name.endswith(".executive"):
        return "executive"
    return name


def floor_mb() -> float:
    p = subprocess.Popen([sys.executable, "-c", FLOOR], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == "up"
        return peak_mb(p.pid)
    finally:
        p.kill()
        p.wait()


def main() -> None:
    floor = floor_mb()
    peaks: dict[str, float] = {}
    with Stack(load_world().scenario(seed=1), executives=True, client="bench") as stack:
        got: list[dict] = []
        stack.bus.subscribe(Report, lambda m, e: got.append(json.loads(m.json)))
        stack.start()
        pids = dict(stack.pids)
        last = 0.0
        while not got:
            stack.bus.listen(0.1)
            stack.check()
            if time.monotonic() - last > 1.0:  # the peaks so far (a process may exit first)
                last = time.monotonic()
                for name, pid in pids.items():
                    peaks[name] = max(peaks.get(name, 0.0), peak_mb(pid))
        for name, pid in pids.items():
            peaks[name] = max(peaks.get(name, 0.0), peak_mb(pid))
    by_kind: dict[str, float] = {}
    for name, mb in peaks.items():
        k = kind_of(name)
        by_kind[k] = max(by_kind.get(k, 0.0), mb)
    robot = max(by_kind.get(k, 0.0) for k in ("executive", "behaviors", "controller"))
    for k, mb in sorted(by_kind.items()):
        print(f"  {k:12s} {mb:6.1f} MB peak ({mb - floor:+.1f} over the floor)")
    print(f"  {'floor':12s} {floor:6.1f} MB (python + pyzmq + msgpack, a socket)")
    result = {f"{k}_rss_mb": round(mb, 1) for k, mb in sorted(by_kind.items())}
    result.update(
        floor_rss_mb=round(floor, 1),
        robot_process_rss_mb=round(robot, 1),
        robot_over_floor=round(robot / floor, 2),
        processes=len(peaks),
        report_ok=bool(got and got[0]["ok"]),
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
