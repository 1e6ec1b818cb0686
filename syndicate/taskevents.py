"""Whether the executives publish their life-cycle events (``tdl.NodeEvent``).

A module of its own, light to import: a robot's executive reads it at start.
"""

from __future__ import annotations

import os

TASK_EVENTS_ENV = "SYNDICATE_TASK_EVENTS"


def task_events() -> bool:
    """Whether the executives publish their life-cycle events (``tdl.NodeEvent``): the
    launcher sets ``SYNDICATE_TASK_EVENTS=1`` for its children when a run is viewed or
    recorded."""
    return os.environ.get(TASK_EVENTS_ENV) == "1"
