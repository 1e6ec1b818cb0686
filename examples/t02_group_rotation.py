"""Tutorial 2: four spar-carriers carry two spars through a rotation about a point.

The whole stack runs as processes: the bus, the simulator (lockstep), and each
carrier's controller and behaviors. This script is one more module on the
bus, with a TDL executive: it has each carrier grab its spar, then rotates
the group of four 90 degrees about a point beside it. The group primitive
gives every member one angular profile and one start time, so the formation
stays rigid during the rotation, not only at its ends; the script measures
that from every pose the simulator published.

Run it (about five seconds):

    python examples/t02_group_rotation.py
"""

from __future__ import annotations

import itertools
import math
import time

from behaviors import grab, group_rotate
from simulator.messages import Poses
from syndicate.launcher import Stack
from tdl import goal

CARRIERS = ["carrier-1", "carrier-2", "carrier-3", "carrier-4"]
PIVOT = (3.0, -1.0)  # m


def carrier(name: str, x: float, y: float, theta_deg: float) -> dict:
    return {
        "name": name,
        "kind": "spar-carrier",
        "pose": {"x_m": x, "y_m": y, "theta_deg": theta_deg},
    }


def spar(name: str, y: float) -> dict:
    return {
        "name": name,
        "kind": "spar",
        "pose": {"x_m": 0.0, "y_m": y},
        "shapes": [{"box": {"center_m": [0, 0], "size_m": [2.4, 0.1]}}],
    }


SCENARIO = {
    # Two spars 1.5 m apart; two carriers under each, grippers on the spar.
    "robots": [
        carrier("carrier-1", -0.7, -0.39, 90),
        carrier("carrier-2", 0.7, -0.39, 90),
        carrier("carrier-3", -0.7, 1.89, -90),
        carrier("carrier-4", 0.7, 1.89, -90),
    ],
    "parts": [spar("front-spar", 0.0), spar("rear-spar", 1.5)],
}


@goal
def carry_and_rotate(ctx):
    for c in CARRIERS:
        part = "front-spar" if c in ("carrier-1", "carrier-2") else "rear-spar"
        yield grab(c, part)
        print(f"  {c} holds the {part}", flush=True)
    print(f"rotating the group 90 degrees about {PIVOT}...", flush=True)
    info = yield group_rotate(CARRIERS, *PIVOT, math.pi / 2)
    return info


def spread(p: Poses) -> list[float]:
    pts = {r.name: (r.x, r.y) for r in p.robots}
    return [math.dist(pts[a], pts[b]) for a, b in itertools.combinations(CARRIERS, 2)]


def main() -> None:
    t0 = time.monotonic()
    print("starting the bus, the simulator and 8 robot processes...", flush=True)
    with Stack(SCENARIO, mode="lockstep", client="tutorial") as stack:
        poses: list[Poses] = []
        stack.bus.subscribe(Poses, lambda m, e: poses.append(m))
        root = stack.run(carry_and_rotate())
        world = stack.world()
    info = root.result
    d0 = spread(poses[0])
    deviation = max(abs(d - e) for p in poses for d, e in zip(spread(p), d0))
    print(
        f"\ngroup angular rate {math.degrees(info['omega']):.2f} deg/s (limited by the carrier "
        f"farthest from the pivot), rotation {info['duration']:.2f} s of simulated time"
    )
    for part in world.parts:
        print(
            f"  {part.name}: now at ({part.x:+.3f}, {part.y:+.3f}) m, "
            f"heading {math.degrees(part.theta):+.1f} deg"
        )
    print(
        f"formation: largest change of any pairwise distance over {len(poses)} steps: "
        f"{deviation * 1000:.6f} mm"
    )
    print(
        f"holders' disagreement on the spars: {world.max_disagreement * 1000:.6f} mm; "
        f"collisions: {world.collisions}"
    )
    print(f"done in {time.monotonic() - t0:.1f} s of wall time")


if __name__ == "__main__":
    main()
