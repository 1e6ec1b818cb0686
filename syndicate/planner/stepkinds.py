"""The kinds of planning step, in one table: for each, the leader's task that does it, its
colour in the Gantt chart, and where its duration comes from.

A new kind of step is one entry (:func:`step_kind`): its durations come from
``data/durations.json`` if that has an entry of its name, else from the entry's
``default_s``. Where it falls in a ladder's steps is the model's
(:func:`syndicate.planner.model.ladder_steps`), or the caller's own problem's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

# The leader's task for a step: (its station, its part, the robots the plan names for it,
# in order; none at the "minimal" detail) -> a task call to spawn.
StepTask = Callable[[str, str, list[str]], Any]


@dataclass(frozen=True)
class StepKind:
    """One kind of step: its name, its colour (a Matplotlib colour), its task, and its
    duration when ``data/durations.json`` has none (None: it must have one)."""

    name: str
    colour: str
    task: StepTask
    default_s: float | None = None


STEP_KINDS: dict[str, StepKind] = {}


def step_kind(name: str, colour: str, task: StepTask, default_s: float | None = None) -> StepKind:
    """Add a kind of step to the table (and return it).

    Raises:
        ValueError: a kind of that name is in the table already, or ``default_s`` < 0.
    """
    if name in STEP_KINDS:
        raise ValueError(f"step kind {name!r} is known already")
    if default_s is not None and not default_s >= 0:
        raise ValueError(f"step kind {name!r}: default_s must be >= 0 s, got {default_s}")
    STEP_KINDS[name] = kind = StepKind(name, colour, task, default_s)
    return kind


def _steps() -> Any:
    import syndicate.steps  # the leader's tasks (TDL, the assembly): only when handed down

    return syndicate.steps


def _one(named: list[str]) -> str:
    return named[0] if named else ""


step_kind("fetch_spar", "#4e79a7", lambda st, part, n: _steps().fetch_spar_at(st, part, n))
step_kind("carry_spar", "#76b7b2", lambda st, part, n: _steps().carry_spar_at(st, part))
step_kind("stage_catcher", "#bab0ac", lambda st, p, n: _steps().stage_catcher_at(st, _one(n)))
step_kind("fetch_rib", "#f28e2b", lambda st, part, n: _steps().pick_rib_at(st, part, _one(n)))
step_kind("bring_rib", "#ff9da7", lambda st, part, n: _steps().bring_rib_at(st, part))
step_kind("shuffle", "#e15759", lambda st, part, n: _steps().shuffle_at(st, part))
step_kind("attach", "#59a14f", lambda st, part, n: _steps().attach_at(st, part, _one(n)))
step_kind("insert", "#edc948", lambda st, part, n: _steps().insert_at(st, part))
step_kind("detach", "#b07aa1", lambda st, part, n: _steps().detach_at(st, part))
