"""Simulator benchmark: seven controllers at 50 Hz, lockstep against its floor; realtime pose age.

In one run:

- floor: a bare pyzmq tick/answer loop with the same number of processes: a
  "simulator" process publishes a tick, seven processes each answer it, and the
  next tick goes when all seven have answered; floor_rtf = ticks/s x 0.02 s.
- ours, lockstep: central, the simulator and seven controller processes; every
  controller is given a long rotation about a point, so every step it gets the
  poses and sends a twist, and every step closes on the quiescence barrier.
  lockstep_rtf = simulated seconds per wall second.
- ours, realtime: the same, in realtime mode with poses at 50 Hz; the pose
  age at the controllers (send to receipt, wall clock) from each controller.

The last line of output is a JSON object. Run: ``python benchmarks/sim.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from behaviors.messages import ControllerStatsQuery, Goal
from benchmarks.floor import floor_rtf
from benchmarks.goals import all_took, give_goals
from simulator.messages import Poses
from syndicate.launcher import Stack

ROBOTS = 7
STEP = 0.02


def scenario(rate_hz: float) -> dict:
    robots = [
        {
            "name": f"r{i}",
            "kind": "spar-carrier",
            "pose": {
                "x_m": 3.0 * math.cos(2 * math.pi * i / ROBOTS),
                "y_m": 3.0 * math.sin(2 * math.pi * i / ROBOTS),
                "theta_deg": 0.0,
            },
        }
        for i in range(ROBOTS)
    ]
    return {"robots": robots, "settings": {"step_s": STEP, "pose_rate_hz": rate_hz}}


GOALS = [Goal(1, f"r{i}", "rotate_about", angle=20.0, px=0.0, py=0.0) for i in range(ROBOTS)]


def drive(stack: Stack) -> list:
    """Every controller: a long rotation about the centre (it moves every step)."""
    return give_goals(stack, GOALS)


def time_steps(stack: Stack, steps: list[int], sim_seconds: float) -> tuple[float, int]:
    """Start ``stack`` (its robots given their goals), let it run past its start, then
    time ``sim_seconds`` of its steps (``steps`` gets each Poses' step number): the wall
    seconds and the steps timed."""
    stack.start()
    while not steps or steps[-1] < 50:  # moving, past the start
        stack.bus.listen(0.05)
    s0, t0 = steps[-1], time.perf_counter()
    target = s0 + int(sim_seconds / STEP)
    while steps[-1] < target:
        stack.bus.listen(0.05)
    return time.perf_counter() - t0, steps[-1] - s0


def lockstep_rtf(sim_seconds: float) -> tuple[float, int]:
    with Stack(scenario(50.0), mode="lockstep", behaviors=False, client="bench") as stack:
        steps: list[int] = []
        stack.bus.subscribe(Poses, lambda m, e: steps.append(m.step), queue_length=1)
        took = drive(stack)
        dt, n = time_steps(stack, steps, sim_seconds)
        all_took(took, GOALS)
        return n * STEP / dt, n


def realtime_ages(seconds: float) -> list:
    with Stack(scenario(50.0), mode="realtime", behaviors=False, client="bench") as stack:
        took = drive(stack)
        stack.start()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            stack.bus.listen(0.05)
        all_took(took, GOALS)
        return [
            stack.bus.query(ControllerStatsQuery(), to=f"r{i}.controller", timeout=5)
            for i in range(ROBOTS)
        ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sim-seconds", type=float, default=20.0)
    ap.add_argument("--realtime-seconds", type=float, default=8.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    mp.set_start_method("spawn")
    floors, ours = [], []
    for r in range(args.rounds):
        floors.append(floor_rtf(int(args.sim_seconds / STEP), ROBOTS, STEP))
        rtf, n = lockstep_rtf(args.sim_seconds)
        ours.append(rtf)
        print(
            f"round {r + 1}: floor rtf {floors[-1]:.1f}, lockstep rtf {rtf:.1f} ({n} steps)",
            flush=True,
        )
    stats = realtime_ages(args.realtime_seconds)
    p50 = statistics.median(s.pose_age_ms_p50 for s in stats)
    p99 = max(s.pose_age_ms_p99 for s in stats)
    print(
        f"realtime: pose age at the controllers p50 {p50:.2f} ms, p99 {p99:.2f} ms "
        f"({sum(s.samples for s in stats)} poses)"
    )
    result = {
        "robots": ROBOTS,
        "control_hz": 1 / STEP,
        "lockstep_rtf": round(max(ours), 2),
        "floor_rtf": round(max(floors), 2),
        "lockstep_over_floor": round(max(ours) / max(floors), 3),
        "realtime_pose_age_ms_p50": round(p50, 3),
        "realtime_pose_age_ms_p99": round(p99, 3),
        "targets_met": bool(max(ours) >= 10 and p99 <= 20),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
