"""The planning layer's plans, without running them: valid, near their bound, re-planned."""

from __future__ import annotations

import dataclasses
import json

import pytest

from simulator.model import DataError
from syndicate.planner import greedy, improve, lower_bound, make_problem, plan, sequential_makespan
from syndicate.planner.jit import JIT_KINDS, JIT_MARGIN_S, just_in_time, waiting
from syndicate.planner.model import Problem, Robot
from syndicate.planner.show import gantt, table
from syndicate.planner.validity import problems
from syndicate.site import generate_site, load_site
from syndicate.world import load_world
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def three():
    site = generate_site(3)
    problem = make_problem(site)
    return site, problem, plan(problem, 2.0)


def test_a_generated_site_has_unique_names_and_a_connected_floor(three) -> None:
    import networkx as nx

    site, _, _ = three
    assert site.stations == ["Station1", "Station2", "Station3"]
    names = [m.name for m in site.roster]
    assert len(names) == len(set(names)) == 21
    parts = [p.name for c in site.cells for p in (*c.ladder.spars, *c.ladder.ribs)]
    assert len(parts) == len(set(parts)) == 21 and "L3.rib-5" in parts
    assert nx.is_connected(site.graph())
    # Each cell is the default world moved along x: its parts lie 22 m further each time.
    a, b = (site.cells[i].factory.slots[f"L{i + 1}.rib-1"] for i in (0, 1))
    assert b.x - a.x == pytest.approx(22.0) and b.y == a.y


def test_three_ladders_are_planned_valid_and_at_their_bound(three) -> None:
    _, problem, p = three
    assert problems(problem, p) == []
    assert not p.dropped
    bound = lower_bound(problem)
    assert bound <= p.makespan + 1e-6
    assert p.makespan / bound <= 1.3
    assert sequential_makespan(problem) == pytest.approx(3 * 720.0, abs=1.0)
    # Each ladder is served by its own cell's robots (nobody has to travel).
    for rid, robots in p.assign.items():
        station = problem.roles[rid].ladder
        assert all(problem.robots[n].station == station for n in robots), (rid, robots)


def two_ladders_without(*robots: str) -> Problem:
    """Two ladders' problem with ``robots`` taken off the site's roster."""
    problem = make_problem(generate_site(2))
    for n in robots:
        del problem.robots[n]
    return problem


def test_robots_are_shared_between_stations_when_there_are_too_few() -> None:
    # Two ladders, but one rib-carrier and one rib-catcher on the whole site.
    problem = two_ladders_without("rib-carrier-2", "rib-catcher-2")
    p = plan(problem, 2.0)
    assert problems(problem, p) == [] and not p.dropped
    carriers = [rid for rid, r in problem.roles.items() if r.name == "carrier"]
    assert len(carriers) == 10 and {tuple(p.assign[rid]) for rid in carriers} == {
        ("rib-carrier-1",)
    }
    # One station's rib work waits for the other's, and for the drive between them.
    spans = sorted(
        (
            min(p.start[problem.roles[rid].first] for rid in carriers if rid.startswith(s)),
            max(p.end[problem.roles[rid].last] for rid in carriers if rid.startswith(s)),
        )
        for s in ("Station1", "Station2")
    )
    hop = problem.travel[("Station1", "Station2")]
    assert hop > 0 and spans[1][0] >= spans[0][1] + hop - 1e-6
    assert p.makespan > 720.0 + hop
    assert p.makespan >= lower_bound(problem) - 1e-6


def test_a_broken_plan_is_found_invalid(three) -> None:
    _, problem, p = three
    bad = dict(p.assign)
    bad["Station1:front"] = bad["Station1:rear"]  # the same two robots on both spars
    broken = type(p)(bad, p.start, p.end, p.makespan, "edited", order=p.order)
    assert any("double-booked" in x for x in problems(problem, broken))
    late = dict(p.start)
    late["Station1:carry_spar:L1.rear-spar"] = 0.0  # before its retrieval ends
    early = type(p)(p.assign, late, p.end, p.makespan, "edited", order=p.order)
    assert any(
        "before Station1:fetch_spar:L1.rear-spar ends" in x for x in problems(problem, early)
    )
    # A robot that can not be there yet (available only at 1000 s) is caught too.
    robots = dict(problem.robots)
    robots["rib-catcher-1"] = Robot("rib-catcher-1", "rib-catcher", "Station1", 1000.0)
    later = Problem(problem.steps, problem.roles, robots, problem.travel, problem.ladders)
    assert any("rib-catcher-1 starts Station1:catcher" in x for x in problems(later, p))


def test_re_planning_without_a_lost_robot_gives_its_role_to_the_spare(three) -> None:
    _, problem, p = three
    lost = p.assign["Station2:front"][0]
    robots = {n: r for n, r in problem.robots.items() if n != lost}
    again = Problem(
        problem.steps,
        problem.roles,
        robots,
        problem.travel,
        problem.ladders,
        fixed={"Station2:rear": p.assign["Station2:rear"]},
    )
    q = plan(again, 1.0)
    assert problems(again, q) == [] and not q.dropped
    assert lost not in q.assign["Station2:front"]
    spare = p.assign["Station2:spare"][0]
    assert spare in q.assign["Station2:front"]  # the fifth spar-carrier, as in the paper
    # Its shuffles now need a spar-carrier from another cell, once that one is free.
    helper = q.assign["Station2:spare"][0]
    assert q.robots_of("Station2:shuffle:L2.rib-2", again) == [helper]
    assert again.robots[helper].station != "Station2"
    assert q.makespan > p.makespan


def test_a_re_plan_takes_no_robot_from_a_role_under_way() -> None:
    """spar-carrier-3 lost at 20 s, both rear spars being fetched: Station1's spare must
    come from Station2, but not from its rear team, which holds its spar to the end."""
    site = generate_site(2)
    problem = make_problem(site)
    p = plan(problem, 1.0)
    under_way = (
        "Station1:rear",
        "Station2:rear",
        "Station1:carrier:L1.rib-1",
        "Station2:carrier:L2.rib-1",
        "Station1:catcher",
        "Station2:catcher",
    )
    robots = {
        n: Robot(n, r.kind, r.station, 20.0)
        for n, r in problem.robots.items()
        if n != "spar-carrier-3"
    }
    again = Problem(
        problem.steps,
        problem.roles,
        robots,
        problem.travel,
        problem.ladders,
        fixed={rid: p.assign[rid] for rid in under_way},
        started={
            s: 0.0 for s in ("Station1:fetch_spar:L1.rear-spar", "Station2:fetch_spar:L2.rear-spar")
        },
        now=20.0,
    )
    from syndicate.planner.solve import greedy as greedy_plan

    first = greedy_plan(again)
    for q in (first, plan(again, 1.0)):
        assert problems(again, q) == [] and not q.dropped, q.solver
        helper = q.assign["Station1:spare"][0]
        assert helper not in p.assign["Station2:rear"] and helper.startswith("spar-carrier")
        assert "spar-carrier-3" not in q.assign["Station1:front"]
    # The re-plan is the solver's: the steps under way keep their start, before now (its
    # starts were bounded below by now, so every re-plan was INFEASIBLE and greedy's).
    q = plan(again, 1.0)
    assert q.solver == "cp-sat" and q.status in ("OPTIMAL", "FEASIBLE")
    assert q.makespan <= first.makespan + 1e-6
    assert q.start["Station1:fetch_spar:L1.rear-spar"] == 0.0


def test_greedy_is_feasible_at_once_and_cp_sat_no_worse(three) -> None:
    _, problem, _ = three
    g = greedy(problem)
    # A plan of its own, valid with nothing dropped (the project does not assert on speed).
    assert problems(problem, g) == [] and g.solver == "greedy" and not g.dropped
    assert improve(problem, g, 1.0).makespan <= g.makespan + 1e-6


def test_the_plan_prints_as_a_table_and_a_gantt_chart(three, tmp_path) -> None:
    _, problem, p = three
    text = table(problem, p)
    assert "Station3:insert:L3.rib-5" in text and "rib-carrier-3, rib-catcher-3" in text
    png = gantt(problem, p, tmp_path / "plan.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_a_site_folder_of_two_cells_of_different_worlds(tmp_path) -> None:
    from tests.conftest import ROOT

    (tmp_path / "site.json").write_text(
        json.dumps(
            {
                "description": "two stations: the default cell and a three-rib one",
                "cells": [
                    {"world": None, "offset_m": [0, 0]},
                    {
                        "world": str(ROOT / "examples" / "worlds" / "three-ribs"),
                        "offset_m": [22, 0],
                    },
                ],
            }
        )
    )
    site = load_site(tmp_path)
    assert site.stations == ["Station1", "Station2"] and [g.name for g in site.links] == ["Link1"]
    assert len(site.cells[1].ladder.ribs) == 3
    problem = make_problem(site)
    p = plan(problem, 1.0)
    assert problems(problem, p) == [] and not p.dropped
    assert sum(1 for s in problem.steps if s.startswith("Station2:insert")) == 3
    # What was measured on the default world serves its copies as it is; the three-rib
    # cell's steps are timed on its own floor (syndicate/planner/estimate.py): its one
    # shuffle is at its rib-3, where the check finds a carrier in the catcher's way (its
    # rib-3 is not the default's rib-3, which makes none).
    assert problem.steps["Station1:shuffle:L1.rib-3"].duration == 0.0
    shuffle = {
        s.part: s.duration
        for s in problem.steps.values()
        if s.ladder == "Station2" and s.kind == "shuffle"
    }
    assert shuffle["L2.rib-1"] == shuffle["L2.rib-2"] == 0.0
    assert 100.0 < shuffle["L2.rib-3"] < 170.0  # the measured ones: 134.8 and 135.8 s


def test_bad_sites_are_refused_naming_the_file_and_field(tmp_path) -> None:
    (tmp_path / "site.json").write_text(json.dumps({"cells": [{"world": 3, "offset_m": [0, 0]}]}))
    with pytest.raises(DataError, match=r"site.json.*cells\[0\]\.world"):
        load_site(tmp_path)
    (tmp_path / "site.json").write_text(
        json.dumps(
            {"cells": [{"world": None, "offset_m": [0, 0]}, {"world": None, "offset_m": [5, 0]}]}
        )
    )
    with pytest.raises(DataError, match="cells overlap"):
        load_site(tmp_path)
    with pytest.raises(ValueError, match="ladders"):
        generate_site(0, load_world())


def test_a_plan_that_moves_a_robot_given_its_step_is_not_adoptable(three) -> None:
    from syndicate.planner.process import adoptable

    _, problem, p = three
    other = type(p)(dict(p.assign), p.start, p.end, p.makespan, "edited", order=p.order)
    one, two = "Station1:carrier:L1.rib-1", "Station2:carrier:L2.rib-1"
    a, b = p.assign[one], p.assign[two]
    other.assign[one], other.assign[two] = b, a
    fetch = "Station1:fetch_rib:L1.rib-1"
    assert problem.steps[fetch].roles == (one,)
    assert adoptable(problem, p, other, {"Station1:fetch_spar:L1.rear-spar"}, set())
    assert not adoptable(problem, p, other, {fetch}, set())
    assert not adoptable(problem, p, other, set(), {(one, a[0])})


def test_in_realtime_the_planner_has_a_greedy_plan_at_once_and_takes_cp_sat_s(
    central_thread,
) -> None:
    """Anytime: the plan is there when the planner is built, CP-SAT's comes from a thread."""
    import ipc
    from syndicate.planner.process import Planner
    from tests.conftest import wait_until

    _, address = central_thread
    bus = ipc.Module("planner", address, clock=ipc.lockstep_clock(False))
    try:
        planner = Planner(bus, generate_site(3), budget_s=2.0)
        assert planner.anytime and planner.plan.solver == "greedy"
        assert planner.improver is not None
        problem = planner.problem
        assert problems(problem, planner.plan) == [] and not planner.plan.dropped
        assert wait_until(
            lambda: planner.improver is None, 60, lambda: (bus.listen(0.02), planner.poll())
        )
        # CP-SAT's answer is accounted for, taken when it is shorter, and never longer.
        (imp,) = planner.improvements
        assert imp["adopted"] == (planner.plan.solver == "cp-sat")
        assert imp["adopted"] or imp["why"] == "no better plan found"
        assert problems(problem, planner.plan) == []
        assert planner.plan.makespan <= imp["from_s"] + 1e-6
    finally:
        bus.close()


def test_routes_that_would_meet_on_the_link_are_kept_apart_in_time() -> None:
    """One rib-carrier and one rib-catcher serve both stations: both drive from Station1 to
    Station2 when its ribs are done. Link1 holds one robot at a time in the plan, so one
    of them waits for the other to be through."""
    problem = two_ladders_without("rib-carrier-1", "rib-catcher-2")
    p = plan(problem, 1.0)
    assert problems(problem, p) == [] and not p.dropped
    over = [m for m in p.moves if (m.src, m.dst) == ("Station1", "Station2")]
    assert {m.robot for m in over} == {"rib-carrier-2", "rib-catcher-1"}
    (a, a0, a1), (b, b0, b1) = sorted(m.crossing[0] for m in over)[:2]
    assert a == b == "Link1" and (a1 <= b0 + 1e-6 or b1 <= a0 + 1e-6)
    assert sum(p.wait.values()) > 0
    # The same plan without the wait: its routes meet, and the check says where.
    from syndicate.planner.solve import moves_of

    start, end = p.start, p.end
    bare = type(p)(p.assign, start, end, p.makespan, "edited", order=p.order)
    bare.moves = moves_of(problem, p.assign, p.order, start, end, {})
    found = problems(problem, bare)
    assert any(x.startswith("routes meet in Link1: ") for x in found), found


def _world_with(tmp_path, name: str, spar_carriers: int):
    from tests.conftest import ROOT

    folder = tmp_path / name
    folder.mkdir()
    roster = json.loads((ROOT / "syndicate" / "data" / "roster.json").read_text())
    roster["robots"][0]["count"] = spar_carriers
    (folder / "roster.json").write_text(json.dumps(roster))
    return folder


def test_a_plan_that_cannot_be_staffed_is_refused_naming_the_role(tmp_path, capsys) -> None:
    from syndicate.planner.show import main as plan_main
    from syndicate.planner.validity import unstaffed

    # 3 spar-carriers for a ladder whose spars need 2 and 2, and a spare for the shuffles:
    # the plan used to be 719.9 s, valid, the front spar's steps scheduled with no robot.
    three = _world_with(tmp_path, "three", 3)
    problem = make_problem(load_site(three))
    want = "front-spar hold 2: no spar-carrier left (3 for 2 + 2 holds and a spare)"
    assert unstaffed(problem) == [want]
    assert plan_main(str(three), 0, str(tmp_path / "g.png"), 1.0) == 2
    assert f"the plan is refused: {want}" in capsys.readouterr().err
    # Two cells of 5 and 3 spar-carriers: 8 for four teams of 2, and none left to spare.
    five = _world_with(tmp_path, "five", 5)
    (tmp_path / "site.json").write_text(
        json.dumps(
            {
                "cells": [
                    {"world": str(five), "offset_m": [0, 0]},
                    {"world": str(three), "offset_m": [22, 0]},
                ]
            }
        )
    )
    site = make_problem(load_site(tmp_path))
    assert unstaffed(site) == [
        "Station1: spare: no spar-carrier left (8 for 2 + 2 + 2 + 2 holds and a spare)"
    ]
    # The default world staffs every role.
    assert unstaffed(make_problem(load_site(None))) == []


def test_a_plan_with_a_role_left_unstaffed_is_invalid(three) -> None:
    _, problem, p = three
    assign = {rid: team for rid, team in p.assign.items() if rid != "Station2:front"}
    broken = dataclasses.replace(p, assign=assign)
    assert "Station2:front: no robot (2 spar-carrier needed)" in problems(problem, broken)
    assert problems(problem, p) == []


def test_too_many_ladders_are_refused_with_a_message() -> None:
    with pytest.raises(DataError, match=r"--ladders: expected 1..100 ladders .* got 101"):
        load_site(None, 101)


def test_cp_sat_searches_on_every_core_repeatably_and_reports_its_gap(three) -> None:
    """Every core, the searches interleaved: two solves of the same problem give the same
    plan (a lockstep run repeats), proved optimal (gap 0). A wall limit too short for the
    proof stops it with the hint's plan or better, not proved, and the gap says how far."""
    _, problem, _ = three
    first = greedy(problem)
    a, b = (improve(problem, greedy(problem), 2.0, workers=2) for _ in range(2))
    assert (a.assign, a.start, a.makespan) == (b.assign, b.start, b.makespan)
    assert a.workers == 2 and a.status == "OPTIMAL" and a.gap == 0.0
    assert a.makespan <= first.makespan and problems(problem, a) == []
    big = make_problem(generate_site(10))
    rushed = improve(big, greedy(big), 30.0, workers=2, wall_s=0.01)
    assert rushed.status != "OPTIMAL" and rushed.workers == 2
    assert rushed.gap is None or rushed.gap > 0.0
    assert problems(big, rushed) == []


@pytest.mark.parametrize("world", ["", "more-carriers"])
def test_the_just_in_time_pass_cuts_waiting_without_lengthening_the_makespan(world) -> None:
    """A rib's carrier picks its rib when the insertion will want it, not at once (it
    waited 85 s at the mouth for rib 2, holding it): the fetches and brings move later,
    the makespan stays, the plan stays valid, and no step moves earlier."""
    site = load_site(ROOT / "examples" / "worlds" / world) if world else generate_site(1)
    problem = make_problem(site)
    asap = improve(problem, greedy(problem), 2.0)
    late = just_in_time(problem, asap)
    before, after = late.waiting_s
    assert before == pytest.approx(waiting(problem, asap.start, asap.end))
    assert after == pytest.approx(waiting(problem, late.start, late.end))
    assert after < 0.2 * before and before > 200.0
    assert late.makespan == pytest.approx(asap.makespan)
    assert problems(problem, late) == []
    assert late.jit and all(problem.steps[s].kind in JIT_KINDS for s in late.jit)
    for s in problem.steps:
        assert late.start[s] >= asap.start[s] - 1e-9
        if s in late.jit:
            nxt = [late.start[t] for t, u in problem.steps.items() if s in u.preds]
            assert late.end[s] == pytest.approx(min(nxt) - JIT_MARGIN_S)
        else:
            assert late.start[s] == asap.start[s]
    # plan() is greedy, CP-SAT, then this pass.
    assert plan(problem, 2.0).jit == late.jit


def test_where_the_carries_cross_the_rib_road_the_plan_fetches_the_first_rib_after_them() -> None:
    """narrow-link's carries cross the rib road (the cell's own tree fetches the first rib
    after them): the plan does too. Planned as soon as possible, rib 1 came along the road
    into the rear group's way and the run stopped (FloorBlocked at 349 s); now ok, 3 ribs,
    440.7 s. A floor whose road is kept free fetches it at once."""
    narrow = make_problem(load_site(ROOT / "examples" / "worlds" / "narrow-link"))
    p = plan(narrow, 2.0)
    carries = [s for s, st in narrow.steps.items() if st.kind == "carry_spar"]
    assert p.start["Station1:fetch_rib:rib-1"] >= max(p.end[s] for s in carries)
    assert problems(narrow, p) == []
    free = make_problem(load_site(ROOT / "examples" / "worlds" / "three-ribs"))
    q = plan(free, 2.0, jit=False)
    assert q.start["Station1:fetch_rib:rib-1"] == 0.0


def test_a_re_plan_after_a_role_is_over_is_the_solvers_and_valid() -> None:
    """Mid-run, a rib's carrier role that is over (its insertion ended) holds its robot no
    more: the checker took it for a span at the re-plan's time, inside the next rib's role
    of the same rib-carrier, called the solver's plan double-booked and fell back to the
    greedy one, double-booked the same (benchmarks/mixed_sites.py found 12 of 18 re-plans
    so). What is left is now planned by CP-SAT, and valid."""
    from syndicate.planner.replan import remaining, replan

    problem = make_problem(load_site(None))
    p = plan(problem, 1.0, jit=False)  # as the run hands the steps down: as soon as ready
    now = p.end["Station1:insert:rib-1"] + 1.0
    began = {s: b for s, b in p.start.items() if b <= now}
    ended = {s for s in began if p.end[s] <= now}
    assert "Station1:fetch_rib:rib-2" in began and "Station1:fetch_rib:rib-2" not in ended
    left, lost = remaining(problem, p, now, began, ended, set(), set())
    assert lost == []
    new = replan(left)
    assert problems(left, new) == []
    assert new.solver == "cp-sat"
    assert new.makespan == pytest.approx(p.makespan, abs=1.0)


def test_a_rib_carrier_is_lent_from_the_next_cell_when_that_ends_the_site_sooner() -> None:
    # more-carriers has two rib-carriers, the default cell beside it one: the second may
    # carry some of the default cell's ribs (the case: 719.9 s without).
    problem = make_problem(load_site(ROOT / "examples" / "sites" / "spare-next-door"))
    alone, lent = plan(problem, 2.0), plan(problem, 2.0, lend=True)
    assert problems(problem, alone) == [] and problems(problem, lent) == []
    away = {
        (rid, n)
        for rid, team in lent.assign.items()
        for n in team
        if problem.roles[rid].name == "carrier"
        and problem.robots[n].station != problem.roles[rid].ladder
    }
    assert away and all(rid.startswith("Station2:") for rid, _ in away)
    assert {problem.robots[n].station for _, n in away} == {"Station1"}
    assert alone.makespan == pytest.approx(719.9, abs=0.5)
    assert lent.makespan < 0.95 * alone.makespan
    # Without lending, no carrier leaves its cell.
    assert all(
        problem.robots[n].station == problem.roles[rid].ladder
        for rid, team in alone.assign.items()
        if problem.roles[rid].name == "carrier"
        for n in team
    )
