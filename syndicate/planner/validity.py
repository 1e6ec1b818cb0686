"""A plan's validity: what the tests and ``syndicate plan`` check of every plan."""

from __future__ import annotations

import itertools

from syndicate.planner.model import Problem
from syndicate.planner.solve import EPS, INF, Plan, clashes, moves_of, role_span


def unstaffed(problem: Problem) -> list[str]:
    """The roles the site's robots cannot fill, before any plan is made: per kind, the
    robots there are against what the roles need at once. A spar's team holds it to its
    ladder's end, so every team needs robots of its own; the roles that end (a spare, a
    rib's carrier, the catcher) may be served in turn, so they need the largest of them
    besides. Each names the first role left short and the count, e.g. "front-spar hold 2:
    no spar-carrier left (3 for 2 + 2 holds and a spare)"; empty: every role can be
    staffed (whether a plan does is :func:`problems`' to say)."""
    out = []
    many = len(problem.ladders) > 1
    index = {lad: i for i, lad in enumerate(problem.ladders)}
    kinds = sorted({r.kind for r in problem.roles.values()})
    for kind in kinds:
        have = sum(1 for b in problem.robots.values() if b.kind == kind)
        roles = [r for r in problem.roles.values() if r.kind == kind]
        teams = sorted(
            (r for r in roles if r.last is None),
            key=lambda r: (index.get(r.ladder, 0), r.name != "rear"),
        )
        turns = [r for r in roles if r.last is not None]
        besides = max((r.count for r in turns), default=0)
        need = sum(r.count for r in teams) + besides
        if have >= need:
            continue
        left, short = have, None
        for r in teams:
            if left < r.count:
                spar = problem.steps[r.first].part
                short = (r.ladder, f"{spar} hold {left + 1}")
                break
            left -= r.count
        if short is None:
            first = min(turns, key=lambda r: (index.get(r.ladder, 0), r.id))
            short = (first.ladder, first.name if first.name != "carrier" else "a rib's carrier")
        ladder, what = short
        if teams:
            counts = " + ".join(str(r.count) for r in teams)
            spare = " and a spare" if besides else ""
            why = f"{have} for {counts} holds{spare}"
        else:
            why = f"{have} for {need}"
        out.append(f"{ladder + ': ' if many else ''}{what}: no {kind} left ({why})")
    return out


def problems(problem: Problem, plan: Plan) -> list[str]:
    """What is wrong with ``plan`` (empty: it is valid): a role staffed with the wrong
    number or kind of robots; a robot in two roles at once, or in a role before it can
    have come over from its cell; a step before its predecessors end; a robot on two
    ladders without the travel between them; a robot's route that meets another's in a
    region at the same time, or that arrives after its role has begun."""
    out = []
    for rid, role in problem.roles.items():  # a role left unstaffed leaves its steps undone
        if rid not in plan.assign and rid not in problem.fixed:
            out.append(f"{rid}: no robot ({role.count} {role.kind} needed)")
    for s in plan.dropped:
        out.append(f"{s}: no robot can serve it")
    for rid, robots in plan.assign.items():
        role = problem.roles[rid]
        if len(robots) != role.count:
            out.append(f"{rid}: {len(robots)} robots, needs {role.count}")
        for n in robots:
            if problem.robots[n].kind != role.kind:
                out.append(f"{rid}: {n} is a {problem.robots[n].kind}, not a {role.kind}")
    for s, st in problem.steps.items():
        if plan.start.get(s, INF) == INF or s in problem.started or s in problem.done:
            continue  # (a re-plan's steps begun or over are history, not the plan's)
        for p in st.preds:
            if plan.end.get(p, INF) > plan.start[s] + EPS:
                out.append(f"{s} starts at {plan.start[s]:.1f} s, before {p} ends")
    spans: dict[str, list[tuple[float, float, str]]] = {}
    for rid, robots in plan.assign.items():
        if problem.roles[rid].last in problem.done:
            # Over before a re-plan: it holds its robots no more (its steps, history, are
            # scheduled at the re-plan's time, a span of nothing inside the robot's next).
            continue
        span = role_span(problem, plan.start, plan.end, rid)
        if span is None or span[0] == INF:
            continue
        a, b = span
        if problem.roles[rid].last is None:
            b = INF  # a spar's team holds it to the end
        for n in robots:
            spans.setdefault(n, []).append((a, b, rid))
    for n, items in spans.items():  # a robot's first role: not before it can be there
        a, _, rid = min(items)
        if rid in problem.fixed:
            continue  # under way: it is there
        ready = problem.robots[n].available + problem.travel_s(n, problem.roles[rid].ladder)
        if a + EPS < ready:
            out.append(f"{n} starts {rid} at {a:.1f} s, before it can be there ({ready:.1f} s)")
    for n, items in spans.items():
        items.sort()
        for (_a0, b0, r0), (a1, _b1, r1) in itertools.pairwise(items):
            hop = problem.travel.get((problem.roles[r0].ladder, problem.roles[r1].ladder), 0.0)
            if a1 + EPS < b0 + hop + plan.wait.get((n, r1), 0.0):
                out.append(f"{n} double-booked: {r0} until {b0:.1f} s, {r1} from {a1:.1f} s")
    moves = moves_of(problem, plan.assign, plan.order, plan.start, plan.end, plan.wait)
    if sorted(moves, key=repr) != sorted(plan.moves, key=repr):
        out.append("the plan's routes are not the ones its schedule implies")
    for m in moves:
        begin = plan.start.get(problem.roles[m.role].first, INF)
        if begin + EPS < m.arrive:
            out.append(f"{m.robot} arrives for {m.role} at {m.arrive:.1f} s, after {begin:.1f} s")
    for a, b, region, by in clashes(moves):
        out.append(
            f"routes meet in {region}: {a.robot} ({a.src} to {a.dst}) and {b.robot} "
            f"({b.src} to {b.dst}), {by:.1f} s"
        )
    return out
