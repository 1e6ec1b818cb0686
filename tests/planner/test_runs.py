"""The planning layer running the assembly: several ladders, re-planning, levels of detail.

Each run is one ``syndicate`` command (its processes are the launcher's, stopped at its
end, also on failure), run with the suite's other long runs, two at a time
(tests/world_runs.py); each test checks one run's report.
"""

from __future__ import annotations

import pytest

from ipc.child import available_cpus
from syndicate.launcher import split_fleet
from syndicate.report import comparable


@pytest.mark.timeout(1600)
def test_a_robot_breaks_down_and_the_planner_completes_both_ladders(suite_runs) -> None:
    """Two ladders at two stations in one run, of a world other than the default (three
    ribs each); spar-carrier-3 (of Station1's front spar) breaks down at 20 s: its process
    leaves the bus, its spare takes its hold, and the spare of the other cell comes over
    for Station1's carrier shuffles. The one-process placement, where a robot that breaks
    down is a process of its own all the same: 67 s here against 139 to 157 s with a
    process per robot, which the default world's placements test runs."""
    run = suite_runs.result("planner:breakdown")
    code, out, data = run.code, run.out, run.report
    assert code == 0 and data["ok"], data["error"]
    assert data["unintended_collisions"] == 0 and data["collisions"] == []
    assert data["ladders_complete"] == 2 and data["ribs_installed"] == 6
    replans = data["replans"]
    assert replans and "spar-carrier-3 lost" in replans[0]["why"]
    front = data["plan"]["assignment"]["Station1:front"]
    assert "spar-carrier-3" not in front and "spar-carrier-5" in front
    table = {r["name"]: r for r in data["robots"]}
    assert table["spar-carrier-3"]["lost"] and table["spar-carrier-3"]["workspace"] == "Parking1"
    assert "cell change" in out
    # The front spar went in with the spare, where it belongs.
    assert max(data["ladders"]["Station1"]["spar_errors_mm"].values()) < 5.0


@pytest.mark.timeout(1600)
def test_a_breakdown_that_leaves_a_role_no_robot_stops_the_run_naming_the_steps(
    suite_runs,
) -> None:
    """three-ribs' only rib-carrier breaks down at 150 s, as it sets off for rib 2: no
    robot is left for a rib's carrier. The run stops there (it no longer re-plans the
    ribs' steps away, unstaffed, to find out later), names the steps that can no longer be
    done, and keeps what was done: the spars placed, rib 1 in."""
    run = suite_runs.result("planner:no-robot-left")
    code, data = run.code, run.report
    assert code == 1 and not data["ok"]
    stopped = data["plan"]["stopped"]
    # Noticed as its executive leaves the bus, or as its step fails for want of it: in
    # lockstep, a step or a few after 150 s on a loaded machine.
    assert 150.0 <= stopped["sim_time_s"] < 152.0
    assert "rib-carrier-1" in stopped["why"]
    assert stopped["unstaffed"] == ["a rib's carrier: no rib-carrier left (0 for 1)"]
    undone = stopped["steps"]
    for rib in ("rib-2", "rib-3"):
        for kind in ("fetch_rib", "bring_rib", "insert", "detach"):
            assert f"Station1:{kind}:{rib}" in undone
    assert data["error"].startswith(f"stopped at {stopped['sim_time_s']:.1f} s: {stopped['why']}")
    assert f"{len(undone)} steps can no longer be done: {undone[0]}" in data["error"]
    # What was done is kept: both spars carried, rib 1 inserted, nothing done twice or lost.
    done = data["plan"]["steps"]
    assert {"Station1:carry_spar:rear-spar", "Station1:insert:rib-1"} <= set(done)
    assert not set(done) & set(undone)
    assert data["ribs_installed"] == 1 and data["unintended_collisions"] == 0
    # Stopped at once: nothing was handed down after the breakdown.
    assert all(begin <= stopped["sim_time_s"] for begin, _ in done.values())


@pytest.mark.timeout(1600)
def test_a_minimal_and_a_partial_command_are_inferred_and_checked(suite_runs) -> None:
    """ "insert rib-3 at Station1" names no robot; "... rib-4 ... with rib-carrier-1"
    names one: the leader infers the rest from its fleet table."""
    run = suite_runs.result("planner:minimal-command")
    code, data = run.code, run.report
    assert code == 0 and data["ok"], data["error"]
    assert data["unintended_collisions"] == 0
    assert data["ribs_installed"] == 2
    assert set(data["rib_errors_mm"]) == {"rib-3", "rib-4"}
    assert max(data["rib_errors_mm"].values()) < 5.0
    steps = [(s["step"], s["detail"]) for s in data["per_step"]]
    assert ("rib insertion", "rib-3") in steps and ("rib insertion", "rib-4") in steps
    assert steps.index(("rib insertion", "rib-3")) < steps.index(("rib insertion", "rib-4"))


@pytest.mark.timeout(1600)
def test_a_planned_lockstep_run_is_the_same_in_two_placements(suite_runs) -> None:
    """The planner hands the leader each step from its own loop. In lockstep that must
    happen in the simulated step whose events made it due, whatever the threads and
    processes do: the one-process run and the run with a process a core (the fleet shared
    among them, each bound to its CPU), side by side, give the same report but for the
    wall clock. (Before ``ipc.Module.on_idle`` the spawns left one step late in some runs:
    31,859 and 31,860 steps in two runs of more-carriers.) The default world's other
    placements give its report too (tests/syndicate/test_demo.py)."""
    runs = {p: suite_runs.result(f"planner:{p}") for p in ("one", "cores")}
    for placement, run in runs.items():
        assert run.code == 0, f"{placement}: {run.out[-3000:]}"
    one, cores = runs["one"].report, runs["cores"].report
    assert one["ok"] and one["ribs_installed"] == 3 and one["unintended_collisions"] == 0
    assert one["plan"]["steps"]  # the planner's account: every step's start and end
    robots = [r["name"] for r in one["robots"]]
    shares = [s for s in split_fleet(robots, available_cpus()) if s]
    assert (one["processes"], cores["processes"]) == (1, len(shares))
    assert comparable(one) == comparable(cores)


@pytest.mark.timeout(1600)
@pytest.mark.parametrize("name", ["planner:one", "world:pillars"])
def test_the_plan_of_a_world_is_its_run_within_5_percent(suite_runs, name) -> None:
    """The plan's durations are the measured ones moved by each floor's own motions
    (syndicate/planner/estimate.py): three-ribs (the default floor, another ladder) and
    pillars (its station 15 m further, pillars in the link) run within 5 % of their
    plans. With the measured durations as they are, pillars was planned at 401.2 s and
    ran 593.4 s (48 % over; benchmarks/plan_vs_run.py)."""
    data = suite_runs.result(name).report
    assert data["ok"], data["error"]
    planned, run = data["plan"]["planned_makespan_s"], data["makespan_s"]
    print(f"{name}: planned {planned:.1f} s, ran {run:.1f} s")
    assert abs(run - planned) / planned <= 0.05
