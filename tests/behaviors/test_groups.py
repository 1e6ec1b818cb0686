"""Group primitives in lockstep: two carriers holding one spar stay rigid throughout."""

from __future__ import annotations

import itertools
import math

import pytest

from behaviors import grab, group_move, group_rotate, rotation_limits
from simulator.model import load_kinds
from tdl import goal
from tests.behaviors.rig import Rig, robot, spar

CARRIERS = ["c1", "c2"]


def scenario() -> dict:
    # Two carriers facing the spar from below, their grippers under it.
    return {
        "robots": [
            robot("c1", "spar-carrier", -0.6, -0.39, 90.0),
            robot("c2", "spar-carrier", 0.6, -0.39, 90.0),
        ],
        "parts": [spar("spar", 0.0, 0.0, length=2.0)],
    }


@goal
def carry(ctx, method: str):
    for c in CARRIERS:
        yield grab(c, "spar")
    info = yield group_rotate(CARRIERS, 1.7, -2.3, math.pi / 2)  # about an arbitrary point
    # then move the group: the spar's frame from where it is to (3, 1), heading 30 degrees
    state = yield ctx.query(__import__("simulator.messages").messages.WorldQuery(), to="simulator")
    s = next(p for p in state.parts if p.name == "spar")
    how = yield group_move(CARRIERS, (s.x, s.y, s.theta), (3.0, 1.0, math.radians(30)), method)
    return info, how


def pairwise(p) -> float:
    pts = {r.name: (r.x, r.y) for r in p.robots}
    return math.dist(pts["c1"], pts["c2"])


@pytest.mark.parametrize("method", ["pole", "centroid"])
@pytest.mark.timeout(180)
def test_a_group_holding_a_spar_rotates_and_moves_rigidly(procs, sock_dir, method) -> None:
    with Rig(procs, sock_dir, scenario()) as rig:
        root = rig.run(carry(method))
        assert root.achieved, rig.executive.dump()
        info, how = root.result
        world = rig.world()
    assert how == method
    d0 = pairwise(rig.poses[0])
    deviation = max(abs(pairwise(p) - d0) for p in rig.poses)
    print(
        f"{len(rig.poses)} steps, largest change of the pairwise distance "
        f"{deviation * 1000:.6f} mm, spar disagreement {world.max_disagreement * 1000:.6f} mm"
    )
    assert deviation <= 1e-3
    assert world.max_disagreement <= 1e-3
    s = next(p for p in world.parts if p.name == "spar")
    assert math.hypot(s.x - 3.0, s.y - 1.0) <= 1e-3
    assert abs(math.remainder(s.theta - math.radians(30), 2 * math.pi)) <= math.radians(0.1)
    assert rig.collisions == []
    # The group's angular rate respected every member's limits (V_max >= w * r).
    kinds = load_kinds()
    k = kinds["spar-carrier"]
    r_far = max(math.hypot(x - 1.7, y + 2.3) for x, y in ((-0.6, -0.39), (0.6, -0.39)))
    assert info["omega"] <= k.max_turn_rate + 1e-12
    assert info["omega"] * r_far <= k.max_speed + 1e-12
    # Rotating: the carriers really moved between the ends (it was not only checked at them).
    moving = [
        p
        for p, q in itertools.pairwise(rig.poses)
        if math.dist((p.robots[0].x, p.robots[0].y), (q.robots[0].x, q.robots[0].y)) > 1e-4
    ]
    assert len(moving) > 50


def test_group_rotation_limits() -> None:
    # w <= min turn rate, and V_max >= w * r for every member
    w, a = rotation_limits([(2.0, 0.5, 0.5, 1.0, 2.0), (0.5, 0.4, 0.4, 0.6, 1.0)])
    assert w == pytest.approx(0.25) and a == pytest.approx(0.25)
    w, _ = rotation_limits([(0.0, 0.5, 0.5, 0.7, 2.0)])
    assert w == pytest.approx(0.7)
