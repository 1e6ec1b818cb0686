"""The simulator's guard on its own (no bus): what a commanded twist may do to a robot."""

from __future__ import annotations

import math

import pytest

from simulator import World, parse_scenario
from simulator.guard import DROP_OVER, CommandGuard

DT = 0.02


def r(name, kind, x, y, th=0.0):
    return {"name": name, "kind": kind, "pose": {"x_m": x, "y_m": y, "theta_deg": th}}


def guarded(robots, parts=(), deadline=3 * DT) -> World:
    w = World(parse_scenario({"robots": list(robots), "parts": list(parts)}))
    w.guard = CommandGuard(deadline)
    return w


def spar():
    return {
        "name": "spar",
        "kind": "spar",
        "pose": {"x_m": 0.0, "y_m": 0.0},
        "shapes": [{"box": {"center_m": [0, 0], "size_m": [2.0, 0.1]}}],
    }


def speeds(w: World, name: str, steps: int, command=None) -> list[float]:
    """The robot's speed over each of ``steps`` steps (m/s), commanding ``command`` before
    each step if given."""
    out = []
    for _ in range(steps):
        if command is not None:
            w.command(name, *command)
        before = w.robots[name].pose
        w.advance(DT)
        out.append(w.robots[name].pose.distance(before) / DT)
    return out


@pytest.mark.parametrize(
    "twist", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1e308, 0.0, 0.0), (0.0, 0.0, -1e3)]
)
def test_a_twist_not_finite_or_far_beyond_the_limits_is_refused_and_counted(twist) -> None:
    w = guarded([r("a", "spar-carrier", 0.0, 0.0)])
    for _ in range(10):
        assert not w.command("a", *twist, sender="a.controller")
        w.advance(DT)
    p = w.robots["a"].pose
    assert (p.x, p.y, p.theta) == (0.0, 0.0, 0.0)  # never moved
    assert w.guard.counts.refused == {"a.controller": 10}


def test_a_twist_a_little_over_the_limits_is_scaled_onto_them_and_keeps_its_direction() -> None:
    w = guarded([r("a", "spar-carrier", 0.0, 0.0)])
    kind = w.robots["a"].kind
    over = kind.max_speed * (DROP_OVER - 0.1)
    v = speeds(w, "a", 200, (over * 0.6, over * 0.8, 0.0))
    assert max(v) <= kind.max_speed * (1 + 1e-9)
    assert v[-1] == pytest.approx(kind.max_speed, rel=1e-9)
    p = w.robots["a"].pose
    assert math.atan2(p.y, p.x) == pytest.approx(math.atan2(0.8, 0.6), abs=1e-9)
    assert w.guard.counts.clamped == 200


def test_a_robot_speeds_up_no_faster_than_its_kind_accelerates_but_stops_at_once() -> None:
    w = guarded([r("a", "spar-carrier", 0.0, 0.0)])
    kind = w.robots["a"].kind
    v = speeds(w, "a", 100, (kind.max_speed, 0.0, 0.0))
    gains = [b - a for a, b in zip([0.0, *v], v)]
    assert max(gains) <= kind.max_accel * DT * (1 + 2e-6)
    assert v[-1] == pytest.approx(kind.max_speed)
    assert speeds(w, "a", 1, (0.0, 0.0, 0.0)) == [0.0]  # braking is not bounded


def test_a_differential_base_does_not_do_the_sideways_part_of_a_command() -> None:
    w = guarded([r("d", "diff-drive", 0.0, 0.0, 90.0), r("o", "rib-carrier", 0.0, 3.0, 90.0)])
    for _ in range(50):
        for name in ("d", "o"):
            w.command(name, 0.004, 0.006, 0.0)
        w.advance(DT)
    d, o = w.robots["d"].pose, w.robots["o"].pose
    # Facing +y: its body x is the world's y. The omni base drifts to -x, it does not.
    assert d.x == pytest.approx(0.0, abs=1e-12) and d.y == pytest.approx(50 * DT * 0.004)
    assert o.x == pytest.approx(-50 * DT * 0.006) and o.y - 3.0 == pytest.approx(50 * DT * 0.004)
    assert w.guard.counts.lateral_dropped == 50


def test_a_robot_whose_commands_stop_coming_is_stopped_after_the_deadline() -> None:
    w = guarded([r("a", "rib-carrier", 0.0, 0.0)])
    w.command("a", 0.008, 0.0, 0.0)  # within one step's speed-up (0.4 m/s2 for 20 ms): no ramp
    v = speeds(w, "a", 10)
    # The command of t = 0 holds through the deadline (3 steps), then the robot stands.
    assert v[:4] == [pytest.approx(0.008)] * 4
    assert v[4:] == [0.0] * 6
    assert w.held("a") and w.guard.counts.stale_stops == 1
    w.command("a", 0.008, 0.0, 0.0)  # a fresh command lets it go
    assert speeds(w, "a", 1) == [pytest.approx(0.008)] and not w.held("a")


def test_a_group_holding_a_part_is_held_together_while_one_member_is_stale() -> None:
    w = guarded(
        [r("c1", "spar-carrier", -0.6, -0.39, 90.0), r("c2", "spar-carrier", 0.6, -0.39, 90.0)],
        [spar()],
    )
    assert w.grab("c1", "spar")[0] and w.grab("c2", "spar")[0]
    d0 = w.robots["c1"].pose.distance(w.robots["c2"].pose)
    # Both drive the spar the same way (body -y is world +x); then c1's commands stop.
    for _ in range(5):
        for c in ("c1", "c2"):
            w.command(c, 0.0, -0.01, 0.0)
        w.advance(DT)
    for _ in range(20):
        w.command("c2", 0.0, -0.01, 0.0)  # c2's controller goes on
        w.advance(DT)
    assert w.held("c1") and w.held("c2")
    gap = w.robots["c1"].pose.distance(w.robots["c2"].pose)
    assert abs(gap - d0) < 1e-12  # the spar's carriers did not stretch
    assert w.max_formation_deviation() < 1e-12
    x_held = w.robots["c2"].pose.x
    w.command("c2", 0.0, -0.01, 0.0)
    w.advance(DT)
    assert w.robots["c2"].pose.x == x_held  # still held: c1 is not back
    for c in ("c1", "c2"):
        w.command(c, 0.0, -0.01, 0.0)
    w.advance(DT)
    assert not w.held("c1") and not w.held("c2")
    assert w.robots["c2"].pose.x == pytest.approx(x_held + 0.01 * DT)
    assert w.max_formation_deviation() < 1e-12


def test_a_world_without_a_guard_applies_a_scripts_twist_as_it_is() -> None:
    w = World(parse_scenario({"robots": [r("a", "spar-carrier", 0.0, 0.0)]}))
    w.command("a", 2.0, 0.0, 0.0)  # four times the kind's speed: a script's own physics
    assert speeds(w, "a", 50) == [pytest.approx(2.0)] * 50
