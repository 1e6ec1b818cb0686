"""Demo benchmark: the 23-process assembly in lockstep (wall time, real-time factor) and in
realtime (pose age at the controllers, formation deviation of the carrying groups).

The assembly is what ``syndicate demo`` runs (so far: both spars retrieved and
carried into place; the ribs are not implemented yet). The last line of
output is a JSON object. Run: ``python benchmarks/demo.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from behaviors.messages import ControllerStatsQuery
from syndicate.launcher import Stack
from syndicate.messages import Report
from syndicate.world import load_world


def run(mode: str) -> tuple[dict, list]:
    world = load_world()
    with Stack(world.scenario(), mode=mode, executives=True, client="bench") as stack:
        got: list[dict] = []
        stack.bus.subscribe(Report, lambda m, e: got.append(json.loads(m.json)))
        stack.start()
        while not got:
            stack.bus.listen(0.1)
            stack.check()
        stats = [
            stack.bus.query(ControllerStatsQuery(), to=f"{m.name}.controller", timeout=10)
            for m in world.roster
        ]
        return got[0], stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    lock = []
    for r in range(args.rounds):
        rep, _ = run("lockstep")
        lock.append(rep)
        print(
            f"lockstep round {r + 1}: {rep['sim_seconds']:.2f} s simulated in "
            f"{rep['wall_seconds']:.2f} s wall",
            flush=True,
        )
    best = min(lock, key=lambda r: r["wall_seconds"])
    rt, stats = run("realtime")
    ages = sorted(s.pose_age_ms_p99 for s in stats if s.samples)
    print(
        f"realtime: {rt['sim_seconds']:.1f} s; formation deviation "
        f"{rt['max_formation_deviation_mm']:.3f} mm; collisions {rt['unintended_collisions']}"
    )
    result = {
        "lockstep_wall_s": best["wall_seconds"],
        "lockstep_sim_s": best["sim_seconds"],
        "lockstep_rtf": round(best["sim_seconds"] / best["wall_seconds"], 2),
        "lockstep_max_formation_deviation_mm": best["max_formation_deviation_mm"],
        "realtime_pose_age_ms_p99": round(max(ages), 3) if ages else None,
        "realtime_max_formation_deviation_mm": rt["max_formation_deviation_mm"],
        "realtime_unintended_collisions": rt["unintended_collisions"],
        "realtime_ok": rt["ok"],
        "processes": 23,
        "scope": "spar retrieval and carrying only (ribs not implemented yet)",
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
