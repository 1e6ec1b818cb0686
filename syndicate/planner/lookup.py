"""What the planner's decisions read of a plan, made once a plan rather than once a look.

The running planner looks at the plan whenever its module goes idle, in lockstep at least
once a simulated step. Each look walked every step and, for each, every role (which roles
does this step start?), and sorted the steps by their planned start: on a site of 10
ladders, 400 steps by 100 roles, some 40,000 tests a step, a cost that grew with the
square of the site. They change only with the plan (a re-plan, CP-SAT's improvement
taken), so they are made once for it; what the decisions conclude is the same, in the
same order.
"""

from __future__ import annotations

from syndicate.planner.model import Problem
from syndicate.planner.solve import Plan

INF = float("inf")


class PlanLookup:
    """The steps of ``problem`` in ``plan``'s order, and the roles each step starts;
    made again when either is replaced (the planner replaces them, never edits them)."""

    def __init__(self) -> None:
        self._problem: Problem | None = None
        self._plan: Plan | None = None
        self.order: list[str] = []  # steps by planned start, then id
        self._starts: dict[str, list[str]] = {}  # step -> the roles it starts, in order
        self._failed = -1
        self._given_up: frozenset[str] = frozenset()

    def of(self, problem: Problem, plan: Plan) -> PlanLookup:
        """This lookup, made for ``problem`` and ``plan`` if it was for others."""
        if problem is not self._problem or plan is not self._plan:
            self._problem, self._plan, self._failed = problem, plan, -1
            self.order = sorted(problem.steps, key=lambda s: (plan.start.get(s, INF), s))
            self._starts = {}
            for rid, role in problem.roles.items():  # in the roles' order, as walked before
                self._starts.setdefault(role.first, []).append(rid)
        return self

    def starts(self, step: str) -> list[str]:
        """The roles whose span ``step`` starts."""
        return self._starts.get(step, [])

    def given_up(self, failed: dict[str, str]) -> frozenset[str]:
        """The plan's dropped steps, the ``failed`` ones, and every step after them; made
        again when a step fails (``failed`` only grows)."""
        assert self._problem is not None and self._plan is not None
        if len(failed) != self._failed:
            seeds = set(self._plan.dropped) | set(failed)
            self._given_up = frozenset(with_successors(self._problem, seeds))
            self._failed = len(failed)
        return self._given_up


def with_successors(problem: Problem, seeds: set[str]) -> set[str]:
    """``seeds`` and every step after any of them (by the steps' predecessors)."""
    out = set(seeds)
    grew = True
    while grew:
        grew = False
        for s, st in problem.steps.items():
            if s not in out and any(p in out for p in st.preds):
                out.add(s)
                grew = True
    return out
