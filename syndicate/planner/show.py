"""A plan shown: a table of the steps (text) and a Gantt chart (PNG, matplotlib)."""

from __future__ import annotations

from pathlib import Path

from syndicate.planner.model import Problem
from syndicate.planner.solve import INF, WALL_S, Plan
from syndicate.planner.stepkinds import STEP_KINDS


def table(problem: Problem, plan: Plan) -> str:
    """One line per step, by start: when, how long, what, by whom."""
    rows = [f"{'start s':>9} {'end s':>9}  {'step':34} robots"]
    for s in sorted(problem.steps, key=lambda s: (plan.start.get(s, INF), s)):
        st = problem.steps[s]
        if st.duration == 0 and not st.roles:
            continue
        a, b = plan.start.get(s, INF), plan.end.get(s, INF)
        when = f"{a:9.1f} {b:9.1f}" if a < INF else f"{'-':>9} {'-':>9}"
        rows.append(f"{when}  {s:34} {', '.join(plan.robots_of(s, problem)) or '-'}")
    return "\n".join(rows)


def gantt(problem: Problem, plan: Plan, path: str | Path, title: str = "") -> Path:
    """A Gantt chart of the plan, a row per robot, a bar per step it works on."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from syndicate.fleet import natural

    robots = sorted(problem.robots, key=natural)
    fig, ax = plt.subplots(figsize=(12, 0.3 * len(robots) + 1.6))
    for y, n in enumerate(robots):
        for s, st in problem.steps.items():
            if plan.start.get(s, INF) == INF or st.duration <= 0:
                continue
            if n in plan.robots_of(s, problem):
                colour = STEP_KINDS[st.kind].colour
                ax.barh(y, st.duration, left=plan.start[s], color=colour, height=0.7)
    ax.set_yticks(range(len(robots)), robots, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("simulated time (s)")
    ax.set_title(title or f"plan ({plan.solver}): makespan {plan.makespan:.1f} s")
    ax.legend(
        handles=[Patch(color=k.colour, label=k.name) for k in STEP_KINDS.values()],
        fontsize=7,
        loc="lower right",
        ncol=4,
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(
    world: str,
    ladders: int,
    gantt_file: str,
    budget: float,
    out=None,
    wall: float | None = None,
) -> int:
    """``syndicate plan``: the plan of a world or site, as a table and a Gantt chart."""
    import sys

    from simulator.model import DataError
    from syndicate.planner.model import make_problem
    from syndicate.planner.solve import lower_bound, plan, sequential_makespan
    from syndicate.planner.validity import problems, unstaffed
    from syndicate.site import load_site, site_summary

    out = out or sys.stdout
    try:
        site = load_site(world or None, ladders or None)
    except DataError as exc:
        print(f"syndicate plan: the world is refused: {exc}", file=sys.stderr)
        return 2
    problem = make_problem(site)
    short = unstaffed(problem)
    if short:
        for why in short:
            print(f"syndicate plan: the plan is refused: {why}", file=sys.stderr)
        return 2
    p = plan(problem, budget, workers=0, wall_s=WALL_S if wall is None else wall)
    print(site_summary(site), file=out)
    print(table(problem, p), file=out)
    bound, seq = lower_bound(problem), sequential_makespan(problem)
    print(
        f"makespan {p.makespan:.1f} s ({p.solver}{', ' + p.status if p.status else ''}"
        + (f", gap {p.gap:.2%} on {p.workers} workers" if p.gap is not None else "")
        + f", planned in {p.seconds:.2f} s); lower bound {bound:.1f} s "
        f"(x{p.makespan / bound:.3f}); one ladder after another {seq:.1f} s "
        f"(x{seq / p.makespan:.2f} faster)",
        file=out,
    )
    if p.waiting_s is not None:
        before, after = p.waiting_s
        print(
            f"waiting holding parts: {after:.1f} s just in time ({before:.1f} s as soon as "
            f"possible; {len(p.jit)} fetching and bringing steps moved later)",
            file=out,
        )
    for why in p.dropped[:5]:
        print(f"  no robot can serve: {why}", file=out)
    bad = problems(problem, p)
    for b in bad:
        print(f"  INVALID: {b}", file=out)
    path = gantt(problem, p, gantt_file)
    print(f"Gantt chart: {path}", file=out)
    return 2 if bad else 0
