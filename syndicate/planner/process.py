"""The planner on the bus: plans, hands each step to the leader, re-plans, accounts.

Run: ``python -m syndicate.planner [--world DIR | --ladders N] [--detail full]``
(the launcher starts it with ``syndicate demo --ladders N``). It plans before it
says it is ready (so a lockstep run plans the same every time), then hands the
leader each step once the steps before it are over and its robots are done
with their previous roles, as a TDL task spawned on the leader's executive
(``on="leader"``, :mod:`syndicate.steps`) at the chosen level of detail:

- ``full``: every robot named (the leader checks the assignment);
- ``partial``: robots named only where the plan takes them from another cell;
- ``minimal``: no robot named (the leader infers them from its fleet table).

The planner is anytime where the clock is the wall's (realtime): a greedy plan,
feasible, is there at once (under a second for 30 ladders), and CP-SAT improves
it in a thread (:class:`Improver`) while steps are handed down; the improvement
is taken when it keeps every robot already given a step or a move
(:func:`adoptable`), and is logged either way. In lockstep the improvement is
waited for instead, before the planner says it is ready (or, re-planning, with the
clock held): simulated time does not pass while it plans, and a run plans the
same every time.

It re-plans when a robot is lost (its executive leaves the bus), when a step
fails (its robots are then not trusted with the rest) and when a step runs
late (more than ``LATE_FACTOR`` times its estimate plus ``LATE_S``; not a
rib's bring, which waits short of the mouth while another rib goes in). Each
re-plan is logged with its reason. When nothing is left to hand down it sends
the leader its account (:class:`syndicate.messages.PlanDone`).
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Set as AbstractSet
from typing import Any

import ipc
import syndicate.steps as steps
from ipc import ClockTick
from simulator.messages import answer_ready
from syndicate.messages import PlanDone
from syndicate.planner.jit import just_in_time
from syndicate.planner.lookup import PlanLookup, with_successors
from syndicate.planner.model import Problem, Robot, make_problem
from syndicate.planner.replan import REPLAN_BUDGET_S, remaining, replan
from syndicate.planner.solve import (
    INF,
    Plan,
    greedy,
    improve,
    lower_bound,
    plan,
    sequential_makespan,
)
from syndicate.planner.stepkinds import STEP_KINDS
from syndicate.planner.validity import unstaffed
from syndicate.site import Site
from tdl import Executive

log = logging.getLogger("syndicate.planner")
DETAILS = ("full", "partial", "minimal")
LATE_FACTOR, LATE_S = 1.5, 30.0


def task_of(problem: Problem, p: Plan, step: str, detail: str) -> Any:
    """The leader's task for a step, at ``detail``."""
    st = problem.steps[step]
    named = p.robots_of(step, problem) if detail != "minimal" else []
    if detail == "partial":
        named = [n for n in named if problem.robots[n].station != st.ladder]
    kind = STEP_KINDS.get(st.kind)
    if kind is not None:
        return kind.task(st.ladder, st.part, named)
    raise ValueError(f"unknown step kind {st.kind!r}")


class Improver:
    """CP-SAT's improvement of ``plan`` for ``problem``, in a thread of its own (the GIL is
    released while CP-SAT searches); :meth:`result` is the plan once it is done."""

    def __init__(self, problem: Problem, plan: Plan, budget_s: float):
        self.problem, self.base = problem, plan
        self._out: Plan | None = None
        self._thread = threading.Thread(
            target=self._run, args=(budget_s,), name="planner-improve", daemon=True
        )
        self._thread.start()

    def _run(self, budget_s: float) -> None:
        try:
            # Off the clock's path (anytime): every core, and the wall time it is given.
            self._out = improve(self.problem, self.base, budget_s, workers=0, wall_s=budget_s)
        except Exception:  # the greedy plan stands; say why
            log.exception("planner: CP-SAT's improvement failed; the greedy plan stands")
            self._out = self.base

    def result(self) -> Plan | None:
        return None if self._thread.is_alive() else self._out


def adoptable(
    problem: Problem, old: Plan, new: Plan, given: set[str], moves: set[tuple[str, str]]
) -> bool:
    """Whether ``new`` can replace ``old`` now: every step handed down (``given``) keeps its
    robots, and every move handed down ((role, robot) in ``moves``) is still the plan's."""
    if any(new.robots_of(s, problem) != old.robots_of(s, problem) for s in given):
        return False
    return all(n in new.assign.get(rid, []) for rid, n in moves)


class Planner:
    """The planning layer on a bus module (cooperative: :meth:`poll` never blocks)."""

    def __init__(self, bus: ipc.Module, site: Site, detail: str = "full", budget_s: float = 2.0):
        if detail not in DETAILS:
            raise ValueError(f"detail: expected one of {', '.join(DETAILS)}, got {detail!r}")
        self.bus, self.site, self.detail = bus, site, detail
        self.problem = make_problem(site)
        # Anytime where time is the wall's; in lockstep planning takes no simulated time.
        self.anytime = not bus.clock.simulated
        self.improver: Improver | None = None
        self.improvements: list[dict] = []
        if self.anytime:
            self.plan = greedy(self.problem)
            self.improver = Improver(self.problem, self.plan, budget_s)
        else:
            self.plan = plan(self.problem, budget_s, jit=False)
        self.first_plan = self.plan
        # What the just-in-time pass would cut of the waiting (the run keeps the plan as
        # soon as possible: docs/planning.md, "Just in time").
        self.waiting = just_in_time(self.problem, self.plan).waiting_s
        self.bound = lower_bound(self.problem)
        self.sequential = sequential_makespan(self.problem)
        self.executive = Executive(bus, agent_timeout=10.0)
        self.nodes: dict[str, Any] = {}  # step -> its node on the leader
        self.moves: dict[tuple[str, str], Any] = {}  # (role, robot) -> its cell change
        self.began: dict[str, float] = {}  # step -> when it was handed down (sim s)
        self.ended: dict[str, float] = {}
        self.failed: dict[str, str] = {}  # step -> why
        self.late: set[str] = set()
        self.lost: set[str] = set()
        self.replans: list[dict] = []
        # A breakdown that left a role no robot: when, why, and the steps it undid.
        self.stopped: dict[str, Any] | None = None
        self.started = False
        self.finished = False
        self.acked = False  # the leader has the account (or is gone)
        self._seen: tuple = ()  # what _decide last looked at
        self._lookup = PlanLookup()  # what the looks read of the plan, made once a plan
        self.origin = 0.0
        bus.on_disconnect(self._disconnected)
        # A timer keeps this module's clock current in lockstep (it is otherwise woken only
        # by what it receives): re-plans are stamped with their time, late steps noticed.
        bus.add_timer(1.0, lambda timer, now: None)
        # And in lockstep every tick, as it had with a timer pending before a module with
        # timers alone was woken only at them (ipc/wakes.py): a cell change departs at the
        # first step of its time, a late step is noticed in the step it is late.
        bus.hold_clock(True)
        bus.subscribe(ClockTick, self._begin)
        bus.on_idle(self._decide)
        answer_ready(bus)

    # ------------------------------------------------------------ the loop

    def _begin(self, tick: ClockTick, env: ipc.Envelope) -> None:
        if not self.started:
            self.started = True
            self.origin = self.bus.clock.now() if not self.bus.clock.simulated else 0.0
            self.bus.unsubscribe(ClockTick, self._begin)

    def now(self) -> float:
        return self.executive.now() - self.origin

    def poll(self) -> None:
        """Run the executive, then hand down what is due (also done whenever the bus module
        goes idle: :meth:`_decide`)."""
        self.executive.step(0)
        self._decide()

    def _decide(self) -> None:
        """Hand down what is due, notice what ended; when all is over, account.

        Called from :meth:`ipc.Module.on_idle` too: a step ended by a handler is followed
        by the next one's spawn before this module reports idle, so in lockstep the spawn
        leaves in the same simulated step whatever the threads do (from the process's loop
        alone it left one step later in some runs and not in others)."""
        self._adopt()
        if not self.started or self.finished:
            return
        # What the decisions read changes only with what the module handles, the time and
        # the plan: called at every idle moment, the look is skipped when none has changed.
        seen = (self.bus.counts.handled, self.now(), id(self.plan), len(self.failed))
        if seen == self._seen:
            return
        self._seen = seen
        self._watch()
        skip = self._given_up()  # once a round: it walks every step's predecessors
        plan = self.plan
        self._dispatch(skip)
        if self.plan is plan and self._over(skip):  # (a re-plan: the next round looks)
            self.finished = True
            self.bus.query_notify(
                PlanDone(json.dumps(self.account())),
                lambda reply, env: setattr(self, "acked", True),
                to="leader",
                timeout=30,
                on_error=self._unacked,
            )
        self.executive.run_agenda()  # the spawns leave now

    def _unacked(self, exc: Exception) -> None:
        log.error("planner: the leader did not take the account: %s", exc)
        self.acked = True

    def _adopt(self) -> None:
        """Take CP-SAT's improvement, once it is there, if it still fits what was handed down."""
        got = self.improver.result() if self.improver else None
        if got is None:
            return
        imp, self.improver = self.improver, None
        if imp.problem is not self.problem:
            return  # a re-plan has overtaken it
        # Not longer (CP-SAT's also travels less, changes less), and it fits what is under way.
        shorter = got is not imp.base and got.makespan <= self.plan.makespan + 1e-6
        fits = adoptable(self.problem, self.plan, got, set(self.nodes), set(self.moves))
        ok = shorter and fits
        why = (
            "taken"
            if ok
            else "no better plan found"
            if got is imp.base
            else "not taken: it is longer"
            if not shorter
            else "not taken: it moves robots already given their steps"
        )
        self.improvements.append(
            {
                "sim_time_s": round(self.now(), 3),
                "makespan_s": round(got.makespan, 3),
                "from_s": round(self.plan.makespan, 3),
                "plan_seconds": round(got.seconds, 3),
                "adopted": ok,
                "why": why,
            }
        )
        log.info(
            "planner: CP-SAT's plan (%.1f s against %.1f s): %s",
            got.makespan,
            self.plan.makespan,
            why,
        )
        if ok:
            if self.plan is self.first_plan:
                self.first_plan = got
            self.plan = got

    def _over(self, skip: AbstractSet[str]) -> bool:
        live = [s for s in self.problem.steps if s not in self.ended and s not in skip]
        return not live and all(n.done for n in self.nodes.values())

    def _given_up(self) -> AbstractSet[str]:
        """Steps that will not run: dropped by the plan, or after a failed one; once the
        run is stopped, every step not over."""
        if self.stopped is not None:
            return set(self.problem.steps) - set(self.ended)
        return self._look().given_up(self.failed)

    def _look(self) -> PlanLookup:
        return self._lookup.of(self.problem, self.plan)

    def _ready(self, step: str) -> bool:
        st = self.problem.steps[step]
        if any(p not in self.ended for p in st.preds):
            return False
        for rid in self._look().starts(step):
            for n in self.plan.assign.get(rid, []):
                seq = self.plan.order.get(n, [])
                i = seq.index(rid) if rid in seq else 0
                if i > 0:
                    before = self.problem.roles[seq[i - 1]]
                    if before.last is None or before.last not in self.ended:
                        return False
        return True

    def _dispatch(self, skip: AbstractSet[str]) -> None:
        self._start_moves(skip)
        for s in self._look().order:
            if s in self.nodes or s in skip or not self._ready(s) or not self._moved_for(s):
                continue
            gone = [n for n in self.plan.robots_of(s, self.problem) if not self.bus.is_connected(n)]
            if gone:  # left the bus, and the news is still on its way to the handler
                for n in gone:
                    self._disconnected(n)
                return
            call = task_of(self.problem, self.plan, s, self.detail)
            self.nodes[s] = self.executive.spawn(call, on="leader")
            self.began[s] = self.now()

    def _start_moves(self, skip: AbstractSet[str]) -> None:
        """Send robots to other cells when the plan says: once each is done with its previous
        role and its departure time (which keeps its route clear of others') has come,
        whether or not the steps before its new role are over (it drives meanwhile)."""
        for m in self.plan.moves:
            first = self.problem.roles[m.role].first
            if (m.role, m.robot) in self.moves or first in skip or first in self.nodes:
                continue
            if self.now() + 1e-6 < m.depart:
                continue
            seq = self.plan.order.get(m.robot, [])
            i = seq.index(m.role) if m.role in seq else 0
            if i > 0:
                last = self.problem.roles[seq[i - 1]].last
                if last is None or last not in self.ended:
                    continue
            self._send_over(m.role, m.robot)

    def _send_over(self, rid: str, n: str) -> None:
        role, robot = self.problem.roles[rid], self.problem.robots[n]
        # The spare is a count, not a name: whichever of the kind is free there.
        named = n if role.name != "spare" and self.detail != "minimal" else ""
        call = steps.enter_cell(role.ladder, named, role.kind, robot.station or "")
        self.moves[(rid, n)] = self.executive.spawn(call, on="leader")

    def _moved_for(self, step: str) -> bool:
        """Whether every robot the plan brings from another cell for the roles this step
        starts has arrived; hands the leader the moves not yet handed down."""
        arrived = True
        for rid in self._look().starts(step):
            role = self.problem.roles[rid]
            for n in self.plan.assign.get(rid, []):
                robot = self.problem.robots[n]
                if robot.station == role.ladder:
                    continue
                node = self.moves.get((rid, n))
                if node is None:  # not sent ahead (the plan has no route for it): now
                    self._send_over(rid, n)
                    arrived = False
                elif not node.done:
                    arrived = False
                elif node.failed:
                    self.failed[step] = f"moving {n} to {role.ladder}: {node.exception}"
                    arrived = False
                else:
                    self.problem.robots[n] = Robot(n, robot.kind, role.ladder, self.now())
        return arrived

    def _watch(self) -> None:
        for s, node in self.nodes.items():
            if s in self.ended or s in self.failed:
                continue
            if node.done:
                if node.failed:
                    why = f"{type(node.exception).__name__}: {node.exception}"
                    self.failed[s] = why
                    robots = self.plan.robots_of(s, self.problem)
                    self._replan(f"{s} failed ({why})", suspects=robots)
                else:
                    self.ended[s] = self.now()
                continue
            took = self.now() - self.began[s]
            st = self.problem.steps[s]
            if st.kind == "bring_rib":
                continue  # it waits short of the mouth for the insertion before it, by design
            planned = st.duration
            if s not in self.late and took > LATE_FACTOR * planned + LATE_S:
                self.late.add(s)
                self._replan(f"{s} late: {took:.1f} s so far, {planned:.1f} s planned")

    # ------------------------------------------------------------ re-planning

    def _disconnected(self, name: str) -> None:
        if name in self.problem.robots and name not in self.lost and self.started:
            self.lost.add(name)
            self._replan(f"{name} lost (its executive left the bus)")

    def _replan(self, why: str, suspects: list[str] | None = None) -> None:
        if self.stopped is not None:
            return  # the run is over: nothing more to plan
        now = self.now()
        old = self.plan
        gone = self.lost | set(suspects or [])
        problem, lost_roles = remaining(
            self.problem, old, now, self.began, self.ended, self.failed, gone
        )
        robots = problem.robots
        # The greedy plan now (anytime: CP-SAT's when it comes), CP-SAT's at once in lockstep;
        # either staffs what can be staffed, so what neither can is known from greedy's.
        new = greedy(problem) if self.anytime else replan(problem, REPLAN_BUDGET_S)
        undone = self._undoable(problem, new, set(lost_roles))
        if undone:
            self._stop(now, why, undone, robots)
            return
        if self.anytime:
            self.improver = Improver(problem, new, REPLAN_BUDGET_S)
        changed = sorted(
            rid
            for rid in set(new.assign) | set(old.assign)
            if new.assign.get(rid) != old.assign.get(rid)
        )
        self.problem, self.plan = problem, new
        entry = {
            "sim_time_s": round(now, 3),
            "why": why,
            "changed": {rid: new.assign.get(rid, []) for rid in changed},
            "dropped": sorted(new.dropped),
            "makespan_s": round(new.makespan, 3),
        }
        self.replans.append(entry)
        log.warning("planner: re-planned at %.1f s: %s; changed %s", now, why, entry["changed"])

    def _undoable(self, problem: Problem, new: Plan, lost_roles: set[str]) -> list[str]:
        """The steps not over that no robot is left for: those of a role under way that
        lost a robot (what it held went with it), of a role the new plan leaves unstaffed,
        the plan's dropped ones, and every step after any of them."""
        short = set(new.dropped) | {
            s
            for s, st in problem.steps.items()
            if s not in self.ended
            for rid in st.roles
            if rid in lost_roles or (rid not in new.assign and rid not in problem.fixed)
        }
        out = with_successors(problem, short) - set(self.ended)
        start = self.plan.start  # in the order the plan had them
        return sorted(out, key=lambda s: (start.get(s, INF), s))

    def _stop(self, now: float, why: str, undone: list[str], robots: dict[str, Robot]) -> None:
        """Stop the run: nothing more is handed down (the steps under way end as they will,
        and what is done stays done), and the account says why and what can no longer be done
        (the roles of those steps against the ``robots`` left, in :func:`unstaffed`'s words)."""
        self.improver = None  # nothing more to take
        pr = self.problem  # the plan's before the breakdown: every role, the lost ones too
        roles = {rid for s in undone for rid in pr.steps[s].roles if rid in pr.roles}
        needed = {r: pr.roles[r] for r in roles}
        short = unstaffed(Problem(pr.steps, needed, robots, pr.travel, pr.ladders))
        self.stopped = {
            "sim_time_s": round(now, 3),
            "why": why,
            "unstaffed": short,
            "steps": undone,
        }
        for s in undone:
            if s not in self.nodes:  # (one under way ends as it will: failed, or done)
                self.failed.setdefault(s, f"not done: {why}")
        log.error(
            "planner: stopped at %.1f s: %s; %d steps can no longer be done: %s",
            now,
            why,
            len(undone),
            ", ".join(undone),
        )

    # ------------------------------------------------------------ the account

    def account(self) -> dict[str, Any]:
        ends = [t for t in self.ended.values()]
        makespan = max(ends, default=0.0)
        busy: dict[str, float] = {n: 0.0 for n in self.first_plan.order}
        for s, t in self.ended.items():
            for n in self.plan.robots_of(s, self.problem):
                busy[n] = busy.get(n, 0.0) + t - self.began[s]
        per_ladder = {}
        for lad in self.problem.ladders:
            ids = [s for s in self.problem.steps if self.problem.steps[s].ladder == lad]
            per_ladder[lad] = {
                "steps": len(ids),
                "done": sum(s in self.ended for s in ids),
                "failed": sorted(s for s in ids if s in self.failed),
                "end_s": round(
                    max((self.ended[s] for s in ids if s in self.ended), default=0.0), 3
                ),
            }
        return {
            "detail": self.detail,
            "solver": self.first_plan.solver,
            "solver_status": self.first_plan.status,
            "plan_seconds": round(self.first_plan.seconds, 3),
            "waiting_s": _waiting(self.waiting),
            "solver_workers": self.first_plan.workers,
            "solver_bound": self.first_plan.bound,  # CP-SAT's, on its objective
            "solver_gap": self.first_plan.gap,  # (found - bound) / found; 0: optimal
            "planned_makespan_s": round(self.first_plan.makespan, 3),
            "lower_bound_s": round(self.bound, 3),
            "sequential_s": round(self.sequential, 3),
            "makespan_s": round(makespan, 3),
            "assignment": self.plan.assign,
            "utilization": {
                n: round(b / makespan, 4) if makespan else 0.0 for n, b in sorted(busy.items())
            },
            "anytime": self.anytime,
            "improvements": self.improvements,
            "replans": self.replans,
            "lost": sorted(self.lost),
            "failed": self.failed,
            "stopped": self.stopped,
            "per_ladder": per_ladder,
            "steps": {
                s: [round(self.began[s], 3), round(self.ended[s], 3)]
                for s in sorted(self.ended, key=lambda s: (self.ended[s], s))
            },
        }


def _waiting(w: tuple[float, float] | None) -> dict[str, float] | None:
    """The first plan's waiting holding parts (s): as run, and after the just-in-time pass."""
    return None if w is None else {"before": round(w[0], 3), "after": round(w[1], 3)}
