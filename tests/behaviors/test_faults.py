"""Faults that touch motion, across processes in realtime: a bus that stalls, a controller
that freezes. No command beyond the kind's limits, no formation bent, no dash to catch up:
the simulator's guard holds the group together and the controllers re-time their plans."""

from __future__ import annotations

import itertools
import math
import os
import signal
import time

import pytest

from behaviors import group_grab, group_translate
from simulator.model import load_kinds
from tdl import goal
from tests.behaviors.rig import Rig
from tests.behaviors.test_groups import CARRIERS, scenario  # two carriers under a spar

DX = 2.5  # m: about 6 s at the carriers' speed
LIMITS = load_kinds()["spar-carrier"]


@goal
def carry(ctx):
    yield group_grab(CARRIERS, "spar")  # both at once: neither's tool meets the other's spar
    yield group_translate(CARRIERS, DX, 0.0)


def _xy(p, name: str) -> tuple[float, float]:
    r = next(r for r in p.robots if r.name == name)
    return r.x, r.y


def freeze_mid_carry(rig: Rig, pid: int, seconds: float) -> float:
    """Run the carry; once the group is a third of the way, freeze ``pid`` for ``seconds``
    (SIGSTOP, SIGCONT); run on to the end. Returns the wall time of the freeze."""
    assert rig.executive is not None
    root = rig.executive.spawn(carry())
    rig.start()
    x0 = _xy(rig.poses[0], "c1")[0] if rig.poses else -0.6
    deadline = time.monotonic() + 120
    while not rig.poses or _xy(rig.poses[-1], "c1")[0] < x0 + DX / 3:
        rig.executive.step(0.02)
        assert time.monotonic() < deadline, "the carry never got a third of the way"
    frozen = time.time()
    os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(seconds)
    finally:
        os.kill(pid, signal.SIGCONT)
    while not root.done:
        rig.executive.step(0.02)
        assert time.monotonic() < deadline, rig.executive.dump()
    rig.executive.raise_failure(root)
    return frozen


def speeds(poses, name: str) -> list[float]:
    """The robot's speed between consecutive poses (m/s of simulated time)."""
    out = []
    for a, b in itertools.pairwise(poses):
        if b.time > a.time:
            out.append(math.dist(_xy(a, name), _xy(b, name)) / (b.time - a.time))
    return out


def spacing_change(poses) -> float:
    d = [math.dist(_xy(p, "c1"), _xy(p, "c2")) for p in poses]
    return max(abs(x - d[0]) for x in d)


@pytest.mark.timeout(180)
def test_central_frozen_for_3_s_mid_carry_stops_the_group_and_it_resumes_within_limits(
    procs, sock_dir
) -> None:
    with Rig(procs, sock_dir, scenario(), mode="realtime") as rig:
        freeze_mid_carry(rig, rig.children["central"].pid, 3.0)
        world = rig.world()
        poses = list(rig.poses)
    end = {r.name: r for r in world.robots}
    fastest = max(max(speeds(poses, c)) for c in CARRIERS)
    print(
        f"commands at most {world.max_command_over_limit:.4f} of the limits; "
        f"{world.stale_stops} stale stops; fastest {fastest:.4f} m/s; formation "
        f"{world.max_formation_deviation * 1000:.3f} mm; {world.collisions} collisions"
    )
    assert world.stale_stops >= 2  # both carriers were stopped while the bus stood still
    assert world.max_command_over_limit <= 1.0 + 1e-6
    assert fastest <= LIMITS.max_speed * (1 + 1e-6)
    assert world.max_formation_deviation <= 0.005
    assert spacing_change(poses) <= 0.005
    assert world.collisions == 0
    assert end["c1"].x == pytest.approx(-0.6 + DX, abs=1e-3)  # the carry completed
    assert end["c2"].x == pytest.approx(0.6 + DX, abs=1e-3)


@pytest.mark.timeout(180)
def test_one_controller_frozen_for_2_s_stops_its_whole_group_and_the_spar_is_not_stretched(
    procs, sock_dir
) -> None:
    with Rig(procs, sock_dir, scenario(), mode="realtime") as rig:
        frozen = freeze_mid_carry(rig, rig.children["c1.controller"].pid, 2.0)
        world = rig.world()
        poses = list(rig.poses)
    after = [p for p in poses if p.stamp >= frozen]
    # The first pose each carrier stands still in, after the freeze: the same one for both
    # (c2's controller went on commanding; the simulator held c2 with c1).
    still = {}
    for c in CARRIERS:
        for a, b in itertools.pairwise(after):
            if math.dist(_xy(a, c), _xy(b, c)) == 0.0:
                still[c] = b.step
                break
    held = [p for p in after if any(r.held for r in p.robots)]
    print(
        f"still from steps {still}; {len(held)} poses held; formation "
        f"{world.max_formation_deviation * 1000:.3f} mm; spacing change "
        f"{spacing_change(poses) * 1000:.3f} mm; commands at most "
        f"{world.max_command_over_limit:.4f} of the limits"
    )
    assert set(still) == set(CARRIERS) and still["c1"] == still["c2"]
    assert held and all(r.held for p in held for r in p.robots)  # held together
    assert spacing_change(poses) <= 0.005
    assert world.max_formation_deviation <= 0.005
    assert world.max_command_over_limit <= 1.0 + 1e-6
    assert max(max(speeds(poses, c)) for c in CARRIERS) <= LIMITS.max_speed * (1 + 1e-6)
    assert world.collisions == 0
    end = {r.name: r for r in world.robots}
    assert end["c1"].x == pytest.approx(-0.6 + DX, abs=1e-3)
