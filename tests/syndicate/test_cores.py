"""The ``cores`` placement's shares of the fleet (its runs: tests/syndicate/test_demo.py)."""

from __future__ import annotations

from syndicate.launcher import Stack, split_fleet


def test_the_fleet_is_shared_in_order_with_a_smaller_share_for_the_system() -> None:
    robots = [f"r{i}" for i in range(70)]
    shares = split_fleet(robots, 2)
    # Consecutive robots together (a cell's work together), every robot once.
    assert [n for share in shares for n in share] == robots
    assert [len(s) for s in shares] == [23, 47]  # the system's half the other's
    assert [len(s) for s in split_fleet(robots, 4)] == [10, 20, 20, 20]
    assert split_fleet(robots, 1) == [robots]
    assert [len(s) for s in split_fleet(robots[:7], 2, system=1.0)] == [4, 3]
    assert [len(s) for s in split_fleet(robots[:2], 4)] == [0, 1, 1, 0]  # none spawned


def test_a_robot_that_breaks_down_is_in_no_share() -> None:
    scenario = {
        "robots": [
            {"name": f"r{i}", "kind": "spar-carrier", "pose": {"x_m": 3.0 * i, "y_m": 0.0}}
            for i in range(6)
        ]
    }
    stack = Stack(scenario, placement="cores", executives=True, cores=3, breakdowns={"r2": 10.0})
    try:
        shares = stack.shares
        assert sorted(n for s in shares for n in s) == ["r0", "r1", "r3", "r4", "r5"]
        assert len(shares) == 3 and all(shares)
    finally:
        stack.close()
