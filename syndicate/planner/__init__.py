"""The planning layer: which robots serve which ladder and step, when, and by which way.

- :mod:`syndicate.planner.model`: the problem (steps, roles, fleet, travel).
- :mod:`syndicate.planner.stepkinds`: the kinds of step, one table (a new one: one entry).
- :mod:`syndicate.planner.solve`: a greedy plan at once, improved by CP-SAT.
- :mod:`syndicate.planner.validity`: a plan's validity (nothing double-booked).
- :mod:`syndicate.planner.show`: the plan as a table and a Gantt chart.
- :mod:`syndicate.planner.process`: the planner on the bus (``python -m syndicate.planner``),
  handing steps to the leader and re-planning when a robot is lost or a step runs late.
"""

from syndicate.planner.model import Problem, Robot, Role, Step, load_durations, make_problem
from syndicate.planner.solve import (
    Plan,
    greedy,
    improve,
    lower_bound,
    plan,
    schedule,
    sequential_makespan,
    utilization,
)
from syndicate.planner.stepkinds import STEP_KINDS, StepKind, step_kind

__all__ = [
    "STEP_KINDS",
    "Plan",
    "Problem",
    "Robot",
    "Role",
    "Step",
    "StepKind",
    "greedy",
    "improve",
    "load_durations",
    "lower_bound",
    "make_problem",
    "plan",
    "schedule",
    "sequential_makespan",
    "step_kind",
    "utilization",
]
