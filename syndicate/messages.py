"""The system's own messages (leader to launcher and viewers), in one place."""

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


@ipc.message("syn.Region")
class RegionShape:
    """A region of the factory floor (a workspace, a corridor, a station...)."""

    name: str
    kind: str
    outline: list[tuple[float, float]]  # m, on the floor (the world frame), counter-clockwise


@ipc.message("syn.Floor")
class Floor:
    """The factory floor's regions: published by the leader once, when the run starts, so
    that a viewer or a recording draws the world that is run (not the default one)."""

    regions: list[RegionShape]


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
