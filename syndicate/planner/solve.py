"""Allocation and scheduling: a feasible plan at once (greedy), improved by CP-SAT.

:func:`greedy` assigns each role, ladder by ladder, the robots of its kind that
can start it soonest (those already in the cell first), and schedules every
step as soon as its predecessors and its robots allow. :func:`improve` hands
the same problem to OR-Tools' CP-SAT (intervals per step, an optional
interval per role and candidate robot, one no-overlap per robot, travel
between cells as set-up time), hinted with the greedy plan and bounded by a
*deterministic* time budget (so a lockstep run plans the same every time),
and keeps whichever plan is shorter. :func:`schedule` turns any allocation into
start times the way the dispatcher will run them: as soon as possible.
"""

from __future__ import annotations

import itertools
import os
import time
from dataclasses import dataclass, field

from syndicate.fleet import natural
from syndicate.planner.model import Problem

INF = float("inf")
EPS = 1e-6  # s: times this close are the same
SCALE = 10  # CP-SAT works in integers: tenths of a second


@dataclass(frozen=True)
class Move:
    """A robot's drive from one cell to another for a role: when it leaves (its previous
    role over, or when it is free, plus any wait the plan gives it to keep its route
    clear), when it arrives, and when it is in each region on the way."""

    robot: str
    role: str
    src: str
    dst: str
    depart: float
    arrive: float
    crossing: tuple[tuple[str, float, float], ...]  # (region, from s, to s), absolute


@dataclass
class Plan:
    assign: dict[str, list[str]]  # role -> robots
    start: dict[str, float]  # step -> start (s)
    end: dict[str, float]
    makespan: float
    solver: str  # "greedy" | "cp-sat"
    status: str = ""  # CP-SAT's status, if it ran
    seconds: float = 0.0  # wall time to plan
    dropped: list[str] = field(default_factory=list)  # steps no robot can serve
    order: dict[str, list[str]] = field(default_factory=dict)  # robot -> its roles, in order
    moves: list[Move] = field(default_factory=list)  # robots changing cells, and their routes
    wait: dict[tuple[str, str], float] = field(default_factory=dict)  # (robot, role) -> s held
    # CP-SAT's proven bound on its objective (makespan first) and its relative gap to the
    # plan's: 0.0 when it proved the plan optimal; None when it did not run or found nothing.
    bound: float | None = None
    gap: float | None = None
    workers: int = 0  # CP-SAT's search workers (0: it did not run)
    # The steps the just-in-time pass moved later (syndicate.planner.jit), and the waiting
    # holding parts before and after the pass (s). A run keeps its plan as soon as
    # possible yet (docs/planning.md, "Just in time").
    jit: tuple[str, ...] = ()
    waiting_s: tuple[float, float] | None = None

    def robots_of(self, step: str, problem: Problem) -> list[str]:
        return [r for role in problem.steps[step].roles for r in self.assign.get(role, [])]


def role_span(problem: Problem, start: dict, end: dict, role: str):
    """When a role holds its robots, (first step's start, last step's end or the ladder's
    end), or None while the steps that say so are not scheduled yet."""
    r = problem.roles[role]
    if r.first not in start:
        return None
    if r.last is None:
        ids = [s for s, st in problem.steps.items() if st.ladder == r.ladder]
        if any(s not in end for s in ids):
            return None
        return start[r.first], max(end[s] for s in ids)
    if r.last not in end:
        return None
    return start[r.first], end[r.last]


def schedule(
    problem: Problem,
    assign: dict[str, list[str]],
    order: dict[str, list[str]],
    wait: dict[tuple[str, str], float] | None = None,
):
    """Start and end of every step, as soon as possible: after its predecessors, and, for
    a role's first step, after each of its robots has ended its previous role and come
    over (``order``: each robot's roles in turn; ``wait``: seconds a robot is held before
    it leaves for a role, to keep its route clear)."""
    wait = wait or {}
    steps = problem.steps
    start: dict[str, float] = {}
    end: dict[str, float] = {}
    ready_of_role: dict[str, float] = {}
    for role, robots in assign.items():
        r = problem.roles[role]
        ready_of_role[role] = max(
            (
                problem.robots[n].available
                + problem.travel_s(n, r.ladder)
                + wait.get((n, role), 0.0)
                for n in robots
                if not order.get(n) or order[n][0] == role
            ),
            default=0.0,
        )
    pending = [s for s in steps if s not in problem.done]
    for s in problem.done:
        start[s] = end[s] = problem.now
    first_of = {r.first: rid for rid, r in problem.roles.items()}
    progress = True
    while pending and progress:
        progress = False
        for s in list(pending):
            st = steps[s]
            if any(p not in end for p in st.preds):
                continue
            t = max([end[p] for p in st.preds] + [problem.now])
            if s in problem.started:  # under way: it began when it began
                start[s], end[s] = problem.started[s], problem.started[s] + st.duration
                pending.remove(s)
                progress = True
                continue
            role = first_of.get(s)
            blocked = False
            if role is not None:
                t = max(t, ready_of_role.get(role, 0.0))
                for robot in assign.get(role, []):
                    seq = order.get(robot, [])
                    i = seq.index(role) if role in seq else 0
                    if i == 0:
                        continue
                    before = seq[i - 1]
                    span = role_span(problem, start, end, before)
                    if span is None or problem.roles[before].last is None:
                        # not known yet, or a team's robot: it holds its spar to the end
                        blocked = span is None
                        t = t if span is None else INF
                        break
                    hop = problem.travel.get(
                        (problem.roles[before].ladder, problem.roles[role].ladder), 0.0
                    )
                    t = max(t, span[1] + wait.get((robot, role), 0.0) + hop)
            if blocked or t == INF:
                continue
            start[s], end[s] = t, t + st.duration
            pending.remove(s)
            progress = True
    for s in pending:  # unreachable (a robot's earlier role never ends): never
        start[s] = end[s] = INF
    return start, end


def moves_of(problem: Problem, assign, order, start, end, wait) -> list[Move]:
    """Every drive from one cell to another that a schedule implies, with its route."""
    out = []
    for n, seq in order.items():
        robot = problem.robots[n]
        here, free = robot.station, robot.available
        for i, rid in enumerate(seq):
            role = problem.roles[rid]
            if i > 0:
                before = problem.roles[seq[i - 1]]
                span = role_span(problem, start, end, seq[i - 1])
                if before.last is None or span is None or span[1] == INF:
                    break  # held to its ladder's end: it goes nowhere after
                here, free = before.ladder, span[1]
            if here is not None and here != role.ladder and role.first in start:
                leave = free + wait.get((n, rid), 0.0)
                path = problem.paths.get((here, role.ladder), ())
                crossing = tuple((g, leave + a, leave + b) for g, a, b in path)
                hop = problem.travel.get((here, role.ladder), 0.0)
                out.append(Move(n, rid, here, role.ladder, leave, leave + hop, crossing))
    return out


def clashes(moves: list[Move]) -> list[tuple[Move, Move, str, float]]:
    """Pairs of drives in one region at once (the earlier leaver first), with how long the
    later one must wait for the region to be clear: the plan's routes hold a region one
    robot at a time, as the floor's reservations would."""
    out = []
    for i, a in enumerate(moves):
        for b in moves[i + 1 :]:
            if a.robot == b.robot:
                continue
            first, then = (a, b) if (a.depart, a.robot) <= (b.depart, b.robot) else (b, a)
            for g, a0, a1 in first.crossing:
                for h, b0, b1 in then.crossing:
                    if g == h and b0 < a1 - EPS and a0 < b1 - EPS:
                        out.append((first, then, g, a1 - b0))
    return out


def _finish(problem: Problem, assign, order, solver: str, t0: float, status: str = "") -> Plan:
    # As soon as possible, then a drive that meets another on the way waits for it: the
    # later leaver is held until the region is clear, and the schedule recomputed.
    wait: dict[tuple[str, str], float] = {}
    for _ in range(10 * max(1, len(problem.robots))):
        start, end = schedule(problem, assign, order, wait)
        moves = moves_of(problem, assign, order, start, end, wait)
        found = clashes(moves)
        if not found:
            break
        _, then, _, by = min(found, key=lambda c: (c[1].depart, c[1].robot))
        key = (then.robot, then.role)
        wait[key] = wait.get(key, 0.0) + by + 0.1
    dropped = [s for s, v in end.items() if v == INF]
    finite = [v for v in end.values() if v != INF]
    makespan = max(finite, default=problem.now)
    return Plan(
        assign,
        start,
        end,
        makespan,
        solver,
        status,
        time.monotonic() - t0,
        dropped,
        order,
        moves,
        wait,
    )


RIB_CARRIERS = 2  # the most rib-carriers the greedy plan gives one ladder


def _carriers(roles) -> list[str]:
    return [r.id for r in roles if r.name == "carrier"]


def greedy(problem: Problem) -> Plan:
    """A feasible plan at once: ladder by ladder, each role gets the robots of its kind that
    can start soonest (in the ladder's own cell first, then by name)."""
    t0 = time.monotonic()
    free_at = {n: b.available for n, b in problem.robots.items()}
    where = {n: b.station for n, b in problem.robots.items()}
    assign: dict[str, list[str]] = {}
    order: dict[str, list[str]] = {n: [] for n in problem.robots}
    # Roles under way keep their robots (re-planning): those robots are no other role's
    # to take while they serve them, whichever ladder is planned first.
    for team in problem.fixed.values():
        for n in team:
            free_at[n] = INF
    # Roles held to the ladder's end first (the spar teams), the spare last: a team robot
    # is never free again, so the others must not take the ones a team needs.
    rank = {"rear": 0, "front": 1, "catcher": 2, "carrier": 3, "spare": 4}
    for ladder in problem.ladders:
        roles = sorted(
            (r for r in problem.roles.values() if r.ladder == ladder),
            key=lambda r: rank.get(r.name, 9),
        )
        # Taken by this ladder's roles: one role each at a time (the ribs' carrier roles
        # follow one another, each robot's in turn).
        taken: set[str] = set()
        turns: list[str] = []  # the ladder's rib-carriers, serving its ribs in turn
        for role in roles:
            if role.id in problem.fixed:
                team = problem.fixed[role.id]
                if role.name == "carrier":  # under way: it serves the later ribs in turn
                    turns += [n for n in team if n not in turns]
            elif role.name == "carrier" and turns:
                team = [turns[sum(r in assign for r in _carriers(roles)) % len(turns)]]
            else:
                cands = [
                    n for n in problem.candidates(role.id) if free_at[n] < INF and n not in taken
                ]
                cands.sort(
                    key=lambda n: (
                        free_at[n] + problem.travel.get((where[n], ladder), 0.0),
                        where[n] != ladder,
                        natural(n),
                    )
                )
                team = cands[: role.count]
                if len(team) < role.count:
                    continue  # nobody left to serve it: its steps are dropped
                if role.name == "carrier":
                    # A second rib-carrier as free, in the cell, picks the next rib while
                    # the first inserts; more would only wait for the rib road.
                    soon = free_at[team[0]] + problem.travel.get((where[team[0]], ladder), 0.0)
                    also = [n for n in cands[1:] if where[n] == ladder and free_at[n] <= soon + EPS]
                    turns = [team[0], *also[: RIB_CARRIERS - 1]]
            assign[role.id] = team
            taken.update(team)
            for n in team:
                order.setdefault(n, []).append(role.id)
        # Availability after this ladder: from its schedule so far.
        start, end = schedule(problem, assign, order)
        for role in roles:
            for n in assign.get(role.id, []):
                span = role_span(problem, start, end, role.id)
                free_at[n] = INF if role.last is None or span is None else span[1]
                where[n] = ladder
    return _finish(problem, assign, order, "greedy", t0)


NEAR_CELLS = 3  # CP-SAT considers a role's robots from this many of the nearest cells


def _near(problem: Problem, role: str, plan: Plan, lend: bool = False) -> list[str]:
    """A role's candidates for CP-SAT: the robots of its kind in the ``NEAR_CELLS`` cells
    nearest its own (by travel), and whoever the greedy plan gave it. Robots from farther
    cells would only lengthen the makespan by their travel, and with them the model grows
    as the square of the site (the 30-ladder model took a minute to build)."""
    r = problem.roles[role]
    cands = problem.candidates(role)
    if r.name == "carrier":
        # A rib's carrier: the ladder's own cell's rib-carriers, and whoever the greedy plan
        # gave any of its ribs (five roles a ladder, each open to three cells' carriers,
        # made CP-SAT take 20 s for 10 ladders instead of one).
        mine = {n for rid in plan.assign if _same_ladder(problem, rid, r) for n in plan.assign[rid]}
        # And (``lend``) those of the nearest cell with more of them than this one: it may
        # lend one.
        lender = _lender(problem, r.ladder, cands) if lend else ""
        return [n for n in cands if n in mine or problem.robots[n].station in (r.ladder, lender)]
    cells = sorted({problem.travel_s(n, r.ladder) for n in cands})[:NEAR_CELLS]
    keep = set(plan.assign.get(role, []))
    return [n for n in cands if n in keep or (cells and problem.travel_s(n, r.ladder) <= cells[-1])]


def _lender(problem: Problem, ladder: str, robots: list[str]) -> str:
    """The cell nearest ``ladder``'s (by travel) with more of ``robots`` than it has ("" if
    none): one that may lend it one."""
    count: dict[str, int] = {}
    for n in robots:
        count[problem.robots[n].station] = count.get(problem.robots[n].station, 0) + 1
    own = count.get(ladder, 0)
    richer = [
        (problem.travel.get((cell, ladder), INF), cell)
        for cell, k in count.items()
        if cell != ladder and k > own
    ]
    return min(richer)[1] if richer else ""


def _same_ladder(problem: Problem, rid: str, role) -> bool:
    other = problem.roles[rid]
    return other.ladder == role.ladder and other.name == role.name


WALL_S = 10.0  # s: the most wall time `syndicate plan`'s search takes (its budget aside)


def improve(
    problem: Problem,
    plan: Plan,
    budget_s: float = 2.0,
    workers: int = 1,
    wall_s: float | None = None,
    lend: bool = False,
) -> Plan:
    """CP-SAT's plan, if it finds a shorter one within ``budget_s`` of deterministic time
    and, if given, ``wall_s`` of wall time, the model's making included (the greedy plan
    otherwise). Roles it can not
    staff are left as the greedy plan left them (dropped).

    ``workers``: CP-SAT's search workers (0: the machine's cores). More than one search
    interleaved, so that a plan still depends on the problem and the budget alone, not on
    the workers or the machine's speed (a lockstep run repeats), unless ``wall_s`` stops
    it first. The plan returned carries CP-SAT's proven bound and gap either way.
    ``lend``: a rib's carrier may also be one of the nearest cell with more rib-carriers
    than its own (by default not: runs with a lent carrier stop, now and then, on the
    borrowing cell's one-lane rib road: docs/planning.md, "Lending across cells")."""
    try:
        from ortools.sat.python import cp_model
    except ImportError:  # the planner still plans, greedily
        return plan
    t0 = time.monotonic()
    m = cp_model.CpModel()
    steps = {s: st for s, st in problem.steps.items() if s not in problem.done}
    roles = {r: problem.roles[r] for r in plan.assign}  # the staffable ones
    live = {
        s for s, st in steps.items() if all(r in roles for r in st.roles) and s not in plan.dropped
    }
    horizon = int(
        SCALE
        * (
            problem.now
            + sum(steps[s].duration for s in live)
            + max([v for v in problem.travel.values() if v < INF], default=0.0) * 2
            + 1
        )
    )
    now = int(SCALE * problem.now)
    dur = {s: round(SCALE * steps[s].duration) for s in live}
    # A step not begun starts now or later; one running keeps its start (before now: an
    # upper bound of now on it made every re-plan infeasible).
    st = {
        s: m.NewIntVar(
            min(now, int(SCALE * problem.started.get(s, problem.now))), horizon, f"s:{s}"
        )
        for s in live
    }
    for s in live:
        for p in steps[s].preds:
            if p in live:
                m.Add(st[s] >= st[p] + dur[p])
        if s in problem.started:
            m.Add(st[s] == int(SCALE * problem.started[s]))
    ladder_end = {}
    for lad in problem.ladders:
        ids = [s for s in live if steps[s].ladder == lad]
        if not ids:
            continue
        e = m.NewIntVar(now, horizon, f"end:{lad}")
        for s in ids:
            m.Add(e >= st[s] + dur[s])
        ladder_end[lad] = e
    makespan = m.NewIntVar(now, horizon, "makespan")
    for e in ladder_end.values():
        m.Add(makespan >= e)
    near = {rid: _near(problem, rid, plan, lend) for rid in roles}
    x: dict[tuple[str, str], object] = {}
    intervals: dict[str, list] = {}
    spans = {}
    for rid, role in roles.items():
        if role.first in live:
            rs = st[role.first]
        elif role.first in problem.done and (role.last is None or role.last in live):
            # Under way, its first step over: its robots are held from now to its end (with
            # no interval, CP-SAT took them for free and double-booked them).
            rs = m.NewConstant(now)
        else:
            continue
        if role.last is None:  # a spar's team holds it to the end: never free again
            re_ = m.NewConstant(horizon)
        elif role.last in live:
            re_ = m.NewIntVar(0, horizon, f"re:{rid}")
            m.Add(re_ == st[role.last] + dur[role.last])
        else:
            continue
        spans[rid] = (rs, re_)
        size = m.NewIntVar(0, horizon, f"size:{rid}")
        m.Add(size == re_ - rs)
        cands = problem.fixed.get(rid) or near[rid]
        chosen = []
        for n in cands:
            b = m.NewBoolVar(f"x:{rid}:{n}")
            x[(rid, n)] = b
            chosen.append(b)
            robot = problem.robots[n]
            ready = int(SCALE * (robot.available + problem.travel_s(n, role.ladder)))
            if ready >= horizon:
                m.Add(b == 0)
                continue
            if rid not in problem.fixed:  # a role under way has its robots there already
                m.Add(rs >= ready).OnlyEnforceIf(b)
            intervals.setdefault(n, []).append(
                m.NewOptionalIntervalVar(rs, size, re_, b, f"i:{rid}:{n}")
            )
            m.AddHint(b, n in plan.assign.get(rid, []))
        m.Add(sum(chosen) == role.count)
    for ivs in intervals.values():
        if len(ivs) > 1:
            m.AddNoOverlap(ivs)
    # A ladder's ribs are inserted in order, so one robot serves its carrier roles in that
    # order: said outright, so that CP-SAT need not search the no-overlap for it.
    for lad in problem.ladders:
        turns = [r for r in roles if roles[r].ladder == lad and roles[r].name == "carrier"]
        for i, a in enumerate(turns):
            for b in turns[i + 1 :]:
                if a not in spans or b not in spans:
                    continue
                for n in set(near[a]) & set(near[b]):
                    if (a, n) in x and (b, n) in x:
                        m.Add(spans[b][0] >= spans[a][1]).OnlyEnforceIf([x[(a, n)], x[(b, n)]])
    # Travel between two roles of one robot at different stations (set-up time), where the
    # problem is small enough to say so pairwise.
    roles_of: dict[str, list[str]] = {}
    for rid, n in x:
        if rid in spans:
            roles_of.setdefault(n, []).append(rid)
    pairs = [
        (a, b, n)
        for n, rids in roles_of.items()
        for a in rids
        for b in rids
        if a < b and roles[a].ladder != roles[b].ladder
    ]
    if len(pairs) <= 20_000:
        for a, b, n in pairs:
            la, lb = roles[a].ladder, roles[b].ladder
            ab = int(SCALE * problem.travel.get((la, lb), 0.0))
            ba = int(SCALE * problem.travel.get((lb, la), 0.0))
            first = m.NewBoolVar(f"o:{a}:{b}:{n}")
            both = [x[(a, n)], x[(b, n)]]
            m.Add(spans[b][0] >= spans[a][1] + ab).OnlyEnforceIf([*both, first])
            m.Add(spans[a][0] >= spans[b][1] + ba).OnlyEnforceIf([*both, first.Not()])
    for s in live:
        if s in plan.start and plan.start[s] < INF:
            m.AddHint(st[s], int(SCALE * plan.start[s]))
    # Lexicographic: the makespan (and each ladder's end), then the travel it takes, then
    # keeping the greedy plan's choices (a robot stays in its cell unless it must move).
    travel_cost = sum(
        int(SCALE * problem.travel_s(n, roles[rid].ladder)) * b
        for (rid, n), b in x.items()
        if problem.travel_s(n, roles[rid].ladder) < INF
    )
    changes = sum(b for (rid, n), b in x.items() if n not in plan.assign.get(rid, []))
    primary = makespan * (len(ladder_end) + 1) + sum(ladder_end.values())
    m.Minimize(primary * 1_000_000 + travel_cost * 100 + changes)
    solver = cp_model.CpSolver()
    solver.parameters.max_deterministic_time = budget_s
    if wall_s is not None:  # the whole improvement's: what making the model took is spent
        solver.parameters.max_time_in_seconds = max(0.01, wall_s - (time.monotonic() - t0))
    searchers = workers or os.cpu_count() or 1
    solver.parameters.num_workers = searchers
    solver.parameters.interleave_search = searchers > 1  # deterministic whatever the workers
    solver.parameters.random_seed = 1
    code = solver.Solve(m)
    status = solver.StatusName(code)
    plan.workers = searchers
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        plan.status = status
        return plan
    found, bound = solver.ObjectiveValue(), solver.BestObjectiveBound()
    gap = 0.0 if code == cp_model.OPTIMAL else (found - bound) / max(abs(found), 1.0)
    assign = {
        rid: sorted(n for n in (problem.fixed.get(rid) or near[rid]) if solver.Value(x[(rid, n)]))
        for rid in spans
    }
    for rid in plan.assign:
        assign.setdefault(rid, plan.assign[rid])
    order: dict[str, list[str]] = {}
    for rid in sorted(spans, key=lambda r: solver.Value(spans[r][0])):
        for n in assign[rid]:
            order.setdefault(n, []).append(rid)
    better = _finish(problem, assign, order, "cp-sat", t0, status)
    better.seconds += plan.seconds
    # Whichever plan is kept, the search's bound and gap are what CP-SAT proved of the model.
    for p in (plan, better):
        p.bound, p.gap, p.workers = bound, round(max(0.0, gap), 6), searchers
    from syndicate.planner.validity import problems  # it imports this module

    wrong = problems(problem, better)
    if wrong:  # never used unchecked: a shorter plan that double-books is no plan
        plan.status = f"{status}; its plan refused: {wrong[0]}"
        return plan
    if problems(problem, plan):
        return better  # a valid plan beats a shorter one that is not
    if better.makespan <= plan.makespan + 1e-6 and len(better.dropped) <= len(plan.dropped):
        return better
    plan.status = status
    return plan


def plan(
    problem: Problem,
    budget_s: float = 2.0,
    workers: int = 1,
    wall_s: float | None = None,
    jit: bool = True,
    lend: bool = False,
) -> Plan:
    """Greedy, then improved by CP-SAT within ``budget_s`` (0: greedy only; ``workers``
    as :func:`improve` takes them; ``wall_s``: the whole plan's wall time, the greedy
    plan's and the model's making included; ``lend`` as :func:`improve` takes it), then,
    if ``jit``, just in time (:func:`syndicate.planner.jit.just_in_time`)."""
    from syndicate.planner.jit import just_in_time  # it imports this module

    t0 = time.monotonic()
    p = greedy(problem)
    left = None if wall_s is None else max(0.01, wall_s - (time.monotonic() - t0))
    p = improve(problem, p, budget_s, workers, left, lend) if budget_s > 0 else p
    return just_in_time(problem, p) if jit else p


def lower_bound(problem: Problem) -> float:
    """The longer of the longest precedence chain and the busiest robot kind's total work
    (step durations times robots) divided by how many robots of that kind there are."""
    longest: dict[str, float] = {}

    def chain(s: str) -> float:
        if s not in longest:
            st = problem.steps[s]
            longest[s] = st.duration + max((chain(p) for p in st.preds), default=0.0)
        return longest[s]

    path = max((chain(s) for s in problem.steps), default=0.0)
    work: dict[str, float] = {}
    for st in problem.steps.values():
        for rid in st.roles:
            role = problem.roles[rid]
            work[role.kind] = work.get(role.kind, 0.0) + st.duration * role.count
    counts: dict[str, int] = {}
    for b in problem.robots.values():
        counts[b.kind] = counts.get(b.kind, 0) + 1
    busiest = max((w / max(1, counts.get(k, 0)) for k, w in work.items()), default=0.0)
    return max(path, busiest)


def sequential_makespan(problem: Problem) -> float:
    """One ladder after another with today's tree: the sum of each ladder's own makespan
    (its steps as soon as possible, its robots always at hand, one rib-carrier for all
    its ribs in turn, as the tree has)."""
    total = 0.0
    for lad in problem.ladders:
        carriers = [r for r in problem.roles.values() if r.ladder == lad and r.name == "carrier"]
        turn = {b.first: a.last for a, b in itertools.pairwise(carriers)}
        end: dict[str, float] = {}
        for s, st in problem.steps.items():  # insertion order is topological per ladder
            if st.ladder == lad:
                preds = [*st.preds, *([turn[s]] if s in turn else [])]
                end[s] = st.duration + max((end[p] for p in preds), default=0.0)
        total += max(end.values(), default=0.0)
    return total


def utilization(problem: Problem, p: Plan) -> dict[str, float]:
    """Each robot's share of the makespan spent working on steps (not merely holding)."""
    busy = {n: 0.0 for n in problem.robots}
    for s, st in problem.steps.items():
        if p.end.get(s, INF) == INF:
            continue
        for n in p.robots_of(s, problem):
            busy[n] += st.duration
    return {n: round(b / p.makespan, 4) if p.makespan > 0 else 0.0 for n, b in busy.items()}
