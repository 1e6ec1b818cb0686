"""Just in time: a plan's steps that only fetch and bring a part, moved as late as what
needs them allows, so that robots wait less holding a part, the makespan unchanged.

The schedule (:func:`syndicate.planner.solve.schedule`) starts every step as soon as it
can. A rib's carrier then picks its rib and drives it to the mouth long before the
insertion can take it, and waits there holding it; a spar's group fetches its spar and
waits in the depot until the spar before it is at the station. This pass takes those
steps (:data:`JIT_KINDS`) latest first and moves each as late as its successors' starts
allow, less :data:`JIT_MARGIN_S` (the durations are estimates), never earlier than it
was. Nothing that ends the plan moves, so its makespan stays; each robot's roles keep
their order, and only start later. The plan is re-checked
(:func:`syndicate.planner.validity.problems`); one the checker faults is not taken.
"""

from __future__ import annotations

import dataclasses

from syndicate.planner.model import Problem
from syndicate.planner.solve import INF, Plan, clashes, moves_of

JIT_KINDS = ("fetch_spar", "fetch_rib", "bring_rib")  # (a carry later: the same wait, elsewhere)
JIT_MARGIN_S = 5.0  # s: a step moved later still ends this long before what needs it
# What a robot waits holding: from the end of the first kind to the start of the second.
HOLDING = {"bring_rib": "insert", "fetch_spar": "carry_spar"}


def waiting(problem: Problem, start: dict[str, float], end: dict[str, float]) -> float:
    """Seconds robots wait holding a part in a schedule: each rib's carrier from its rib
    brought to the rib's insertion, each spar's group from its spar fetched to its carry."""
    total = 0.0
    for t, nxt in problem.steps.items():
        for s in nxt.preds:
            st = problem.steps[s]
            holds = HOLDING.get(st.kind) == nxt.kind and st.part == nxt.part
            if holds and max(start.get(t, INF), end.get(s, INF)) != INF:
                total += max(0.0, start[t] - end[s])
    return total


def just_in_time(problem: Problem, plan: Plan) -> Plan:
    """``plan`` with its fetches and brings as late as they may be (the module's
    docstring); the plan itself when nothing moves or the result is faulted. The plan
    returned lists what it moved in ``jit`` and the waiting before and after."""
    from syndicate.planner.validity import problems  # it imports the solver

    start, end = dict(plan.start), dict(plan.end)
    after: dict[str, list[str]] = {s: [] for s in problem.steps}
    for s, st in problem.steps.items():
        for p in st.preds:
            after.setdefault(p, []).append(s)
    fixed = set(problem.done) | set(problem.started)
    moved: list[str] = []
    # Latest first: a step's successors are placed before it is.
    for s in sorted(problem.steps, key=lambda s: -end.get(s, INF)):
        st = problem.steps[s]
        if st.kind not in JIT_KINDS or s in fixed or end.get(s, INF) == INF:
            continue
        nxt = [start[t] for t in after.get(s, []) if start.get(t, INF) != INF]
        if not nxt:
            continue
        latest = min(nxt) - JIT_MARGIN_S
        if latest > end[s] + 1e-6:
            start[s], end[s] = latest - st.duration, latest
            moved.append(s)
    before = waiting(problem, plan.start, plan.end)
    if not moved:
        return dataclasses.replace(plan, waiting_s=(before, before))
    moves = moves_of(problem, plan.assign, plan.order, start, end, plan.wait)
    late = dataclasses.replace(
        plan,
        start=start,
        end=end,
        moves=moves,
        jit=tuple(sorted(moved)),
        waiting_s=(before, waiting(problem, start, end)),
    )
    if clashes(moves) or problems(problem, late) or late.makespan > plan.makespan + 1e-6:
        return dataclasses.replace(plan, waiting_s=(before, before))
    return late
