"""Scale benchmark: the cost of a lockstep step against the number of robots, beside its floor.

For each fleet size (default 7, 14, 28 and 56 robots), in one run:

- floor: the bare pyzmq tick/answer loop (:mod:`benchmarks.floor`) with as many
  answering processes as the run has controllers: a tick out, an answer from each,
  the next tick when all have answered;
- ours: central, the simulator and one controller process per robot (the
  controllers-only placement of :mod:`benchmarks.sim`), in lockstep at 50 Hz. Each
  robot spins in place about its own centre (``rotate_about`` its own position), so
  every controller receives the poses and sends a twist every step, and no two
  robots ever come near each other: each has a 3 m square of a grid to itself.

The sizes take turns, round after round (``--rounds``, default 3), with the floor
measured before and after each of our runs; the best of each is kept. Reported per
size: the wall milliseconds a step takes, ours and the floor's, and
their ratio (floor step / our step, which is our real-time factor over the floor's).
Linear cost means that ratio holds as the fleet grows: ``scale_ratio_56_over_7`` is
the ratio at the largest size over that at the smallest (target at least 0.8).

Writes a table to stdout and a plot (``--plot``, default ``docs/scale.png``, the one
docs/performance.md shows, if matplotlib is installed). The last line of output is a JSON object.
Run: ``python benchmarks/scale.py [--sizes 7 14 28 56] [--sim-seconds 4]``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from behaviors.messages import Goal
from benchmarks.floor import floor_rtf
from benchmarks.goals import all_took, give_goals
from benchmarks.sim import STEP, time_steps
from simulator.messages import CollisionEvent, Poses
from syndicate.launcher import Stack

# The plot docs/performance.md shows.
PLOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs")
PLOT = os.path.join(PLOT, "scale.png")
SPACING_M = 3.0  # grid pitch: a spar-carrier spinning in place needs about 2.3 m


def grid(n: int) -> list[tuple[float, float]]:
    """``n`` centres on a square grid of ``SPACING_M``, centred on the origin."""
    side = math.ceil(math.sqrt(n))
    off = (side - 1) * SPACING_M / 2
    return [((i % side) * SPACING_M - off, (i // side) * SPACING_M - off) for i in range(n)]


def scenario(n: int) -> dict:
    robots = [
        {"name": f"r{i}", "kind": "spar-carrier", "pose": {"x_m": x, "y_m": y, "theta_deg": 0.0}}
        for i, (x, y) in enumerate(grid(n))
    ]
    return {"robots": robots, "settings": {"step_s": STEP, "pose_rate_hz": 50.0}}


def lockstep(n: int, sim_seconds: float) -> tuple[float, int, int]:
    """Our wall seconds a step, the steps measured and the collisions, for ``n`` robots."""
    with Stack(scenario(n), mode="lockstep", behaviors=False, client="bench") as stack:
        steps: list[int] = []
        collisions: list[CollisionEvent] = []
        stack.bus.subscribe(Poses, lambda m, e: steps.append(m.step), queue_length=1)
        stack.bus.subscribe(CollisionEvent, lambda m, e: collisions.append(m))
        goals = [
            Goal(1, f"r{i}", "rotate_about", angle=100.0, px=x, py=y)
            for i, (x, y) in enumerate(grid(n))
        ]
        took = give_goals(stack, goals)
        dt, n = time_steps(stack, steps, sim_seconds)
        all_took(took, goals)
        return dt / n, n, len(collisions)


def plot(rows: list[dict], path: str) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    sizes = [r["robots"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(sizes, [r["step_ms"] for r in rows], "o-", label="ours (lockstep)")
    a.plot(sizes, [r["floor_step_ms"] for r in rows], "s--", label="floor (tick/answer)")
    a.set_xlabel("robots (controller processes)")
    a.set_ylabel("wall ms per 20 ms step")
    a.set_xticks(sizes)
    a.legend()
    a.grid(alpha=0.3)
    b.plot(sizes, [r["ratio_to_floor"] for r in rows], "o-")
    b.set_ylim(0, max(1.0, max(r["ratio_to_floor"] for r in rows) * 1.2))
    b.set_xlabel("robots (controller processes)")
    b.set_ylabel("floor step / our step")
    b.set_xticks(sizes)
    b.grid(alpha=0.3)
    fig.suptitle("Lockstep step cost against the fleet, beside its floor")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", type=int, nargs="+", default=[7, 14, 28, 56])
    ap.add_argument("--sim-seconds", type=float, default=4.0, help="measured, per size")
    ap.add_argument("--floor-ticks", type=int, default=500)
    ap.add_argument(
        "--rounds", type=int, default=3, help="rounds over the sizes (the best of each is kept)"
    )
    ap.add_argument("--plot", default=PLOT, help="'' for none (default: docs/scale.png)")
    args = ap.parse_args()
    mp.set_start_method("spawn")
    # Wall seconds a step = the step over the real-time factor. The sizes take turns,
    # round after round (the machine's load drifts over minutes: measured one size after
    # the other, the drift between the first size and the last went into their ratio),
    # and the floor is measured before each of our runs and after it; the best of each is
    # kept.
    floors: dict[int, list[float]] = {n: [] for n in args.sizes}
    runs: dict[int, list[tuple[float, int, int]]] = {n: [] for n in args.sizes}
    for k in range(args.rounds):
        for n in args.sizes:
            floors[n].append(STEP / floor_rtf(args.floor_ticks, n, STEP))
            runs[n].append(lockstep(n, args.sim_seconds))
            floors[n].append(STEP / floor_rtf(args.floor_ticks, n, STEP))
            ours, steps, hits = runs[n][-1]
            print(
                f"round {k + 1}, {n:3d} robots: step {ours * 1000:.2f} ms, "
                f"floor {min(floors[n][-2:]) * 1000:.2f} ms ({steps} steps, {hits} collisions)",
                flush=True,
            )
    rows = []
    for n in args.sizes:
        ours, steps, _ = min(runs[n])
        collisions = sum(r[2] for r in runs[n])
        floor_step = min(floors[n])
        rows.append(
            {
                "robots": n,
                "processes": n + 2,
                "step_ms": round(ours * 1000, 3),
                "floor_step_ms": round(floor_step * 1000, 3),
                "ratio_to_floor": round(floor_step / ours, 3),
                "steps": steps,
                "collisions": collisions,
            }
        )
    print("\n| robots | processes | ms a step | floor, ms a step | ratio to the floor |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['robots']} | {r['processes']} | {r['step_ms']:.2f} | "
            f"{r['floor_step_ms']:.2f} | {r['ratio_to_floor']:.3f} |"
        )
    plotted = bool(args.plot) and plot(rows, args.plot)
    print(f"\nplot: {args.plot}" if plotted else "\n(no plot: matplotlib is not installed)")
    result = {
        "sizes": [r["robots"] for r in rows],
        "step_ms": [r["step_ms"] for r in rows],
        "floor_step_ms": [r["floor_step_ms"] for r in rows],
        "ratio_to_floor": [r["ratio_to_floor"] for r in rows],
        "collisions": sum(r["collisions"] for r in rows),
        f"scale_ratio_{rows[-1]['robots']}_over_{rows[0]['robots']}": round(
            rows[-1]["ratio_to_floor"] / rows[0]["ratio_to_floor"], 3
        ),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
