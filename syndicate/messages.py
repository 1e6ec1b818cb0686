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
