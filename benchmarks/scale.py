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

With ``--stack``: the whole stack instead (:mod:`benchmarks.stack`): sites of 1, 3 and 10
ladders (``--ladders``; 7, 21 and 70 robots), each with the planner, in the per-robot,
one-process and cores placements (``--placements``), each timed over ``--window``
simulated seconds past its first 10, beside the floor of as many processes. Reported:
``stack_over_floor_<robots>`` (per-robot placement: its real-time factor over the floor's),
``stack_scale_ratio_<most>_over_<fewest>``, ``site_<ladders>_rtf`` (the fastest placement
at the largest site) and ``site_<ladders>_rss_mb`` (that placement's processes, added up),
with every run's figures; a plot (``--plot``, default ``docs/scale-stack.png``).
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
STACK_PLOT = os.path.join(PLOT, "scale-stack.png")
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


def plot_stack(runs: list, path: str) -> bool:
    """Wall milliseconds a simulated step against the robots, for each placement and its
    floor."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(6, 4))
    for placement in sorted({r.placement for r in runs}):
        mine = sorted((r for r in runs if r.placement == placement), key=lambda r: r.ladders)
        robots = [7 * r.ladders for r in mine]
        ax.plot(robots, [STEP * 1000 / r.rtf for r in mine], "o-", label=f"ours, {placement}")
        ax.plot(
            robots, [STEP * 1000 / r.floor_rtf for r in mine], "s--", label=f"floor, {placement}"
        )
    ax.set_xlabel("robots")
    ax.set_ylabel("wall ms per 20 ms step")
    ax.set_yscale("log")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title("The whole stack in lockstep against the site, beside its floor")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return True


def stack_main(args: argparse.Namespace) -> None:
    from benchmarks.stack import time_site

    runs = []
    for n in args.ladders:
        for placement in args.placements:
            r = time_site(n, placement, window_s=args.window)
            runs.append(r)
            print(
                f"{n:2d} ladders ({7 * n} robots), {placement:9s} {r.processes:3d} processes: "
                f"rtf {r.rtf:.3f}, floor {r.floor_rtf:.1f} ({r.over_floor:.3f}); "
                f"{r.cpu_per_sim_s:.2f} CPU s a simulated s; {r.rss_mb:.0f} MB; "
                f"{r.collisions} collisions",
                flush=True,
            )
    per = {r.ladders: r for r in runs if r.placement == "per-robot"}
    result: dict = {
        "runs": [
            {
                "ladders": r.ladders,
                "robots": 7 * r.ladders,
                "placement": r.placement,
                "processes": r.processes,
                "rtf": round(r.rtf, 3),
                "floor_rtf": round(r.floor_rtf, 3),
                "over_floor": round(r.over_floor, 4),
                "cpu_s_per_sim_s": round(r.cpu_per_sim_s, 3),
                "rss_mb": round(r.rss_mb, 1),
                "collisions": r.collisions,
            }
            for r in runs
        ],
        "collisions": sum(r.collisions for r in runs),
    }
    for n, r in sorted(per.items()):
        result[f"stack_over_floor_{7 * n}"] = round(r.over_floor, 4)
    if len(per) > 1:
        lo, hi = min(per), max(per)
        result[f"stack_scale_ratio_{7 * hi}_over_{7 * lo}"] = round(
            per[hi].over_floor / per[lo].over_floor, 3
        )
    most = max(args.ladders)
    best = max((r for r in runs if r.ladders == most), key=lambda r: r.rtf)
    result[f"site_{most}_rtf"] = round(best.rtf, 3)
    result[f"site_{most}_placement"] = best.placement
    result[f"site_{most}_rss_mb"] = round(best.rss_mb, 1)
    plotted = bool(args.plot) and plot_stack(runs, args.plot)
    print(f"plot: {args.plot}" if plotted else "(no plot)")
    print(json.dumps(result))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--stack", action="store_true", help="the whole stack on sites of ladders")
    ap.add_argument("--ladders", type=int, nargs="+", default=[1, 3, 10])
    ap.add_argument("--placements", nargs="+", default=["per-robot", "one", "cores"])
    ap.add_argument("--window", type=float, default=30.0, help="--stack: simulated s timed")
    ap.add_argument("--sizes", type=int, nargs="+", default=[7, 14, 28, 56])
    ap.add_argument("--sim-seconds", type=float, default=4.0, help="measured, per size")
    ap.add_argument("--floor-ticks", type=int, default=500)
    ap.add_argument(
        "--rounds", type=int, default=3, help="rounds over the sizes (the best of each is kept)"
    )
    ap.add_argument("--plot", default=PLOT, help="'' for none (default: docs/scale.png)")
    args = ap.parse_args()
    mp.set_start_method("spawn")
    if args.stack:
        if args.plot == PLOT:
            args.plot = STACK_PLOT
        stack_main(args)
        return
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
