"""The system's own messages (leader to launcher), in one place."""

from __future__ import annotations

import ipc


@ipc.message("syn.Progress")
class Progress:
    """A step of the assembly started or ended (for the launcher's progress display)."""

    step: str
    detail: str
    state: str  # started | done | failed
    sim_time: float
    wall_time: float


@ipc.message("syn.Report")
class Report:
    """The run report, as JSON text (see docs/assembly.md for its fields)."""

    json: str


@ipc.message("syn.PlanDone")
class PlanDone:
    """The planner to the leader: every step it could hand down is over; its account
    (JSON: the plan, the re-plans, utilization; see docs/planning.md). Answered with
    ``PlanDoneAck`` once the leader has taken it."""

    json: str


@ipc.message("syn.PlanDoneAck")
class PlanDoneAck:
    """The leader has the planner's account."""

    ok: bool
