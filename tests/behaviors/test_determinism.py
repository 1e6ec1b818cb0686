"""Lockstep runs are deterministic for a scenario, in any placement: every pose, every step."""

from __future__ import annotations

import math

import pytest

from behaviors import grab, group_rotate, move_to, rotate_about, translate
from tdl import goal
from tests.behaviors.rig import Rig, robot, spar


def scenario() -> dict:
    return {
        "robots": [
            robot("c1", "spar-carrier", -0.6, -0.39, 90.0),
            robot("c2", "spar-carrier", 0.6, -0.39, 90.0),
            robot("r", "rib-carrier", 2.0, 2.0, 0.0),
        ],
        "parts": [spar("spar", 0.0, 0.0, length=2.0)],
    }


@goal
def busy(ctx):
    # Several robots at once, so that messages of different senders interleave.
    ctx.spawn(move_to("r", 3.0, 2.5, 1.0), label="r-move")
    yield grab("c1", "spar")
    yield grab("c2", "spar")
    yield group_rotate(["c1", "c2"], 0.3, -1.0, 0.8)
    ctx.spawn(rotate_about("r", 2.0, 2.0, -0.5), serial="r-move")
    yield translate("c1", 0.1, 0.0)  # the spar is pulled: the holders now disagree


def run(procs, sock_dir, placement: str) -> list[tuple]:
    with Rig(procs, sock_dir, scenario(), placement=placement) as rig:
        root = rig.run(busy())
        assert root.achieved, rig.executive.dump()
        world = rig.world()
    trace = [
        (p.step, p.time, tuple((r.name, r.x, r.y, r.theta) for r in p.robots)) for p in rig.poses
    ]
    trace.append(("disagreement", world.max_disagreement))
    return trace


@pytest.mark.timeout(300)
def test_same_scenario_twice_and_in_two_placements_gives_the_same_poses(procs, sock_dir):
    first = run(procs, sock_dir, "separate")
    procs.stop_all()
    procs.children.clear()
    again = run(procs, sock_dir, "separate")
    procs.stop_all()
    procs.children.clear()
    grouped = run(procs, sock_dir, "per-robot")
    print(len(first), "steps; last", first[-2])
    assert len(first) > 100
    assert first == again  # bit for bit
    assert first == grouped
    assert first[-1][1] > 0.05  # the pull was measured (m), not hidden
    assert not math.isnan(first[-1][1])
