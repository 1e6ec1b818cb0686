"""Re-planning: the problem that is left mid-run, and its plan.

The planner on the bus (:mod:`syndicate.planner.process`) re-plans when a robot is lost,
a step fails or one runs late; benchmarks/mixed_sites.py times the same re-plans on sites
of many cells. What is left: the steps not over, the running ones at their start, every
robot that is still there free from now, and each role whose first step is under way
kept with its robots, unless one of them is gone (that role is lost, and re-staffed).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping

from syndicate.planner.model import Problem, Robot
from syndicate.planner.solve import Plan, greedy, improve

REPLAN_BUDGET_S = 1.0  # deterministic seconds of CP-SAT per re-plan


def remaining(
    problem: Problem,
    plan: Plan,
    now: float,
    began: Mapping[str, float],
    ended: Collection[str],
    failed: Collection[str],
    gone: Collection[str],
) -> tuple[Problem, list[str]]:
    """The problem left at ``now`` (s) of ``problem``, planned as ``plan``: ``began``,
    each step handed down and when; ``ended`` and ``failed``, the steps over (a failed
    one still holds its start: its robots are not free before it); ``gone``, the robots
    lost. Returns it, and the roles lost with a robot (to staff anew)."""
    running = {s: t for s, t in began.items() if s not in ended}
    fixed = {
        rid: plan.assign.get(rid, [])
        for rid, role in problem.roles.items()
        if role.first in began  # under way: its robots stay (if they still can)
    }
    robots = {
        n: Robot(b.name, b.kind, b.station, now) for n, b in problem.robots.items() if n not in gone
    }
    lost = [rid for rid, team in fixed.items() if any(n in gone for n in team)]
    left = Problem(
        dict(problem.steps),
        {rid: r for rid, r in problem.roles.items() if rid not in lost},
        robots,
        problem.travel,
        problem.ladders,
        {rid: team for rid, team in fixed.items() if rid not in lost},
        set(ended) | set(failed),
        running,
        now,
        problem.paths,
    )
    return left, lost


def replan(problem: Problem, budget_s: float = REPLAN_BUDGET_S) -> Plan:
    """The plan of what is left (:func:`remaining`): greedy's, improved by CP-SAT within
    ``budget_s`` deterministic seconds (0: greedy's alone)."""
    first = greedy(problem)
    return improve(problem, first, budget_s) if budget_s > 0 else first
