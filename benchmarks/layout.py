"""Layout benchmark: how long the pre-run check takes to lay out a world and plan its
carries, how long the carried paths are against a lower bound, and whether a world that
passes the check runs without a failure of geometry.

- ``plan_seconds_default``: the check of the default world (its designer's routes), the
  median of ``--rounds``; ``plan_seconds_obstacles``: the same for a factory with ten
  pillars and racks (``make_worlds.ten_pillars``: no straight row passes them, so both
  carries are planned over the free floor with OMPL). ``obstacles_over_default`` is their
  ratio, measured side by side in the same run.
- ``path_length_over_lower_bound``: for every carry of every example world and of the
  ten-pillar factory, the length of the path of the spar's centre over the shortest path
  a point robot has between the same two places on the same free floor (a visibility
  graph over the floor's corners, searched with networkx); the largest is reported, each
  one in the table. A point robot's path is no longer than any group's, so this bounds
  how far a carry goes out of its way.
- ``runtime_geometry_failures``: every example world that passes the check, run as the
  demo in lockstep (one process each, two at a time): the runs that did not complete, or
  collided, or stopped for a reason of geometry (FloorBlocked, a timeout of a motion, no
  clear hold). ``--no-runs`` leaves the runs out (about 10 minutes on two cores).

Run: ``python benchmarks/layout.py [--rounds 3] [--no-runs]``. Last line: a JSON object.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import networkx as nx
import shapely
from shapely.geometry import LineString

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "examples" / "worlds"))

import make_worlds  # noqa: E402

from simulator.geometry import Pose  # noqa: E402
from simulator.model import load_kinds  # noqa: E402
from syndicate.layout import floor  # noqa: E402
from syndicate.paths import CarryStep  # noqa: E402
from syndicate.precheck import check_world  # noqa: E402
from syndicate.world import World, load_world  # noqa: E402

WORLDS = ROOT / "examples" / "worlds"


def example_worlds() -> list[str]:
    """The example worlds with a factory of their own that the check accepts."""
    return sorted(p.parent.name for p in WORLDS.glob("*/factory.json"))


def path_length(start: Pose, steps: tuple[CarryStep, ...]) -> float:
    """How far the spar's centre travels doing ``steps`` from ``start`` (m): lines by
    their length, rotations about a point by their arc, turns in place not at all."""
    total, at = 0.0, start
    for step in steps:
        motion, end = step.motion(at)
        if len(motion) == 2:
            total += math.hypot(*motion)
        else:
            px, py, angle = motion
            total += math.hypot(at.x - px, at.y - py) * abs(angle)
        at = end
    return total


def point_shortest(free, a: tuple[float, float], b: tuple[float, float]) -> float:
    """The shortest path between ``a`` and ``b`` within ``free`` (m), for a point: the
    visibility graph over the floor's corners (its outline simplified by 1 cm)."""
    room = free.simplify(0.01)
    shapely.prepare(room)
    polys = getattr(room, "geoms", [room])
    corners = {
        c for p in polys for ring in (p.exterior, *p.interiors) for c in list(ring.coords)[:-1]
    }
    nodes = [a, b, *sorted(corners)]
    graph = nx.Graph()
    for u, v in itertools.combinations(nodes, 2):
        if room.covers(LineString([u, v])):
            graph.add_edge(u, v, weight=math.dist(u, v))
    return nx.shortest_path_length(graph, a, b, weight="weight")


def carries_of(world: World, kinds) -> dict[str, tuple[float, float, bool]]:
    """Each spar's carry in ``world``: (its path length, the point robot's, planned)."""
    lay, problems = check_world(world, kinds)
    assert lay is not None and not problems, [str(p) for p in problems]
    f = world.factory
    free = floor(f)
    out = {}
    for spar in world.ladder.spars:
        slot, final = f.slots[spar.name], f.assembled(spar)
        ours = path_length(slot, lay.carries[spar.name])
        lower = point_shortest(free, (slot.x, slot.y), (final.x, final.y))
        planned = f"paths.{spar.name}" in lay.derived
        out[spar.name] = (ours, lower, planned)
    return out


def timed_check(world: World, kinds, rounds: int) -> float:
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        check_world(world, kinds)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


GEOMETRY = ("FloorBlocked", "timed out", "no hold", "collision", "ValueError")


def run_worlds(names: list[str], tmp: Path) -> dict[str, dict]:
    """Each world's demo in lockstep, one process each, two at a time: their reports."""
    pending, running, done = list(names), {}, {}
    while pending or running:
        while pending and len(running) < 2:
            name = pending.pop(0)
            cpu = min({0, 1} - {c for _, c in running.values()})
            cmd = [sys.executable, "-m", "syndicate.cli", "demo", "--placement", "one"]
            cmd += ["--world", str(WORLDS / name), "--report", str(tmp / f"{name}.json")]
            cmd += ["--cpu", str(cpu)]
            proc = subprocess.Popen(
                cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
            )
            running[name] = (proc, cpu)
        for name, (proc, _) in list(running.items()):
            if proc.poll() is None:
                continue
            err = proc.stderr.read() if proc.stderr else ""
            report = tmp / f"{name}.json"
            done[name] = (
                json.loads(report.read_text()) if report.exists() else {"ok": False, "error": err}
            )
            del running[name]
            print(f"  ran {name}: ok={done[name].get('ok')}", flush=True)
        time.sleep(0.2)
    return done


def failed_for_geometry(report: dict) -> bool:
    if not report.get("ok") or report.get("unintended_collisions", 0):
        return True
    return any(word in str(report.get("error") or "") for word in GEOMETRY)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--no-runs", action="store_true", help="leave the demo runs out")
    args = parser.parse_args()
    kinds = load_kinds()
    with tempfile.TemporaryDirectory() as tmp:
        cluttered = Path(tmp) / "ten-pillars.json"
        cluttered.write_text(json.dumps(make_worlds.ten_pillars()))
        ten = load_world(factory=cluttered)
        default = load_world()
        print(f"the check, median of {args.rounds}:")
        plan_default = timed_check(default, kinds, args.rounds)
        plan_obstacles = timed_check(ten, kinds, args.rounds)
        print(f"  default world    {plan_default:6.2f} s")
        many = len(ten.factory.obstacles)
        print(f"  ten pillars      {plan_obstacles:6.2f} s ({many} obstacles)")

        worlds = {"default": default, "ten-pillars": ten}
        names = example_worlds()
        for name in names:
            world = load_world(directory=WORLDS / name)
            if not check_world(world, kinds)[1]:
                worlds[name] = world
        print("\ncarries: the spar's path over a point robot's shortest path")
        ratios = []
        for name, world in worlds.items():
            for spar, (ours, lower, planned) in carries_of(world, kinds).items():
                ratio = ours / lower
                ratios.append(ratio)
                how = "planned" if planned else "structured"
                print(f"  {name:18} {spar:11} {how:10} {ours:6.2f} / {lower:6.2f} m = {ratio:.3f}")

        failures = None
        runnable = [n for n in names if n in worlds]
        if not args.no_runs:
            print(f"\nruns of {len(runnable)} example worlds:")
            reports = run_worlds(runnable, Path(tmp))
            failures = sum(1 for r in reports.values() if failed_for_geometry(r))
            for name, r in reports.items():
                if failed_for_geometry(r):
                    print(f"  {name}: {r.get('error')}")

    result = {
        "plan_seconds_default": round(plan_default, 3),
        "plan_seconds_obstacles": round(plan_obstacles, 3),
        "obstacles_over_default": round(plan_obstacles / plan_default, 1),
        "path_length_over_lower_bound": round(max(ratios), 3),
        "carries_measured": len(ratios),
        "runtime_geometry_failures": failures,
        "worlds_run": None if args.no_runs else len(runnable),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
