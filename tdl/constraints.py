"""Constraints: what a spawn may say about when its task's intervals may start, and when it ends.

Given as keywords to ``ctx.spawn`` (or to ``ctx.constraints(...)`` for a
block of spawns, or ``ctx.constrain(ref, ...)`` for a task already spawned):

================================  ==========================================================
keyword                           TDL
================================  ==========================================================
``label="x"`` (``"x[3]"``)        a label (indexed labels are plain strings)
``serial=ref``                    SERIAL ref: start only after ref is achieved
``sequential_handling=ref``       SEQUENTIAL HANDLING ref
``sequential_expansion=ref``      SEQUENTIAL EXPANSION (PLANNING) ref
``sequential_execution=ref``      SEQUENTIAL EXECUTION (ACHIEVEMENT) ref; alias
                                  ``sequential_achievement``
``parallel=True``                 PARALLEL (the default; says so explicitly)
``wait=True``                     WAIT: the spawning body, a generator, pauses at its next
                                  ``yield`` until the child is achieved
``disable_until=event_or_time``   DISABLE [interval] UNTIL event or (absolute clock) time
``disable_for=s``,                DISABLE [interval] FOR s [AFTER event]
``disable_after=event``
``disable_interval="handling"``   which interval the disable constraints hold (default handling)
``terminate_at=event_or_time``    TERMINATE AT
``terminate_in=s``,               TERMINATE IN s [AFTER event]
``terminate_after=event``
``expand_first=True``             EXPAND FIRST: a goal's execution waits for its whole
                                  subtree to be expanded
``delay_expansion=True``          DELAY EXPANSION: expansion waits until execution is enabled
``handlers=[h(...)]``             EXCEPTION HANDLER (most recently attached is tried first)
``on_terminate=t(...)``           ON TERMINATE: spawn t when this task is terminated (several:
                                 a list; one with its own constraints: ``(t(...), {...})``)
``on="Agent"``                    ON agent: run the task in another agent's executive
``period``, ``max_activations``,  monitors: PERIOD, MAXIMUM ACTIVATE, MAXIMUM TRIGGER,
``max_triggers``,                 ACTIVATE AT / IN
``activate_at``, ``activate_in``
================================  ==========================================================

A *ref* is a spawned node, a label, or a tag: :data:`PREVIOUS` (the previous
spawn in the same body), :data:`THIS` (the task whose body is spawning),
:data:`CHILD` (the task being spawned; :data:`SELF`, TDL's name, is the same
tag). A list of refs means all of them.
An *event* is ``event(ref, interval, point)``; shorthands :func:`handled`,
:func:`expanded`, :func:`achieved`, :func:`started`. A *time* is a number on
the executive's clock (``ctx.now() + 2.0``).

A constraint on an event of a task that is terminated (or whose failure was
handled without a replacement) before the event happens is released, so that
what waited on it does not wait forever.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tdl import lifecycle as L
from tdl.errors import ConstraintError
from tdl.node import Node


class Tag:
    """A relative reference, as TDL's tags (a plain object: it is hashed on every spawn)."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return self.name.upper()


THIS, CHILD, PREVIOUS = Tag("this"), Tag("child"), Tag("previous")
SELF = CHILD  # TDL's SELF in a spawn's own constraints: the task being spawned


@dataclass(frozen=True, slots=True)
class Event:
    """An interval event of a task: ``event(ref, "execution", "completed")``."""

    ref: Any
    interval: int
    point: int

    def __repr__(self) -> str:
        return f"{L.INTERVALS[self.interval]} {self.ref!r} {L.POINTS[self.point]}"


def event(ref: Any, interval: str = "execution", point: str = "completed") -> Event:
    """An event: ``[HANDLING | EXPANSION | EXECUTION] ref [ENABLED | ACTIVE | COMPLETED]``."""
    if point not in L.POINTS:
        raise ConstraintError(f"unknown event point {point!r}: expected {', '.join(L.POINTS)}")
    try:
        return Event(ref, L.parse_interval(interval), L.POINTS.index(point))
    except ValueError as exc:
        raise ConstraintError(str(exc)) from None


def handled(ref: Any) -> Event:
    """``HANDLING ref COMPLETED``."""
    return Event(ref, L.HANDLING, L.COMPLETED)


def expanded(ref: Any) -> Event:
    """``EXPANSION ref COMPLETED``."""
    return Event(ref, L.EXPANSION, L.COMPLETED)


def achieved(ref: Any) -> Event:
    """``EXECUTION ref COMPLETED``: the task is achieved."""
    return Event(ref, L.EXECUTION, L.COMPLETED)


def started(ref: Any, interval: str = "execution") -> Event:
    """``interval ref ACTIVE``."""
    return event(ref, interval, "active")


_REFS = ("serial", "sequential_handling", "sequential_expansion", "sequential_execution")
_EVENT_OR_TIME = ("disable_until", "terminate_at", "activate_at")
_EVENTS = ("disable_after", "terminate_after")
_DURATIONS = ("disable_for", "terminate_in", "activate_in", "period")
_COUNTS = ("max_activations", "max_triggers")
_FLAGS = ("parallel", "wait", "expand_first", "delay_expansion")
_LISTS = (*_REFS, "handlers", "on_terminate")
KNOWN = (
    "label",
    *_REFS,
    *_EVENT_OR_TIME,
    *_EVENTS,
    *_DURATIONS,
    *_COUNTS,
    *_FLAGS,
    "disable_interval",
    "handlers",
    "on_terminate",
    "on",
)


_CACHE: dict[tuple[tuple[str, Any], ...], dict[str, Any]] = {}


def normalize(kw: dict[str, Any]) -> dict[str, Any]:
    """Check constraint keywords and put them in canonical form.

    The result must not be modified: for keywords whose values are tags,
    labels or numbers (the common case, e.g. ``serial=PREVIOUS`` in a loop)
    the same checked dict is returned again.

    Raises:
        ConstraintError: an unknown keyword or a value of the wrong kind (the
            message names the keyword).
    """
    key = tuple(kw.items())
    try:
        cached = _CACHE.get(key)
    except TypeError:  # unhashable values (lists, nodes with __eq__...): no caching
        cached, key = None, None
    if cached is not None:
        return cached
    out = _normalize(kw)
    if (
        key is not None
        and all(isinstance(v, Tag | str | int | float) for v in kw.values())
        and len(_CACHE) < 4096
    ):
        _CACHE[key] = out
    return out


def _normalize(kw: dict[str, Any]) -> dict[str, Any]:
    from tdl.tasks import Kind, TaskCall

    out: dict[str, Any] = {}
    for key, value in kw.items():
        if key == "sequential_achievement":
            key = "sequential_execution"
        if key not in KNOWN:
            raise ConstraintError(f"unknown constraint {key!r} (known: {', '.join(KNOWN)})")
        if value is None or value is False:
            continue
        if key in _REFS:
            value = list(value) if isinstance(value, list | tuple) else [value]
            for r in value:
                if not _is_ref(r):
                    raise ConstraintError(f"{key}: expected a task, a label or a tag, got {r!r}")
        elif key in _EVENT_OR_TIME:
            if not isinstance(value, Event | int | float) or isinstance(value, bool):
                raise ConstraintError(f"{key}: expected an event or a clock time, got {value!r}")
        elif key in _EVENTS:
            if not isinstance(value, Event):
                raise ConstraintError(f"{key}: expected an event, got {value!r}")
        elif key in _DURATIONS:
            if not isinstance(value, int | float) or isinstance(value, bool) or value < 0:
                raise ConstraintError(f"{key}: expected seconds >= 0, got {value!r}")
            if key == "period" and value == 0:
                raise ConstraintError("period: must be > 0 s")
        elif key in _COUNTS:
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ConstraintError(f"{key}: expected a positive int, got {value!r}")
        elif key in _FLAGS:
            if value is not True:
                raise ConstraintError(f"{key}: expected True, got {value!r}")
        elif key == "disable_interval":
            try:
                value = L.parse_interval(value)
            except (ValueError, TypeError) as exc:
                raise ConstraintError(f"disable_interval: {exc}") from None
            if value == L.TERMINATION:
                raise ConstraintError("disable_interval: termination cannot be disabled")
        elif key == "handlers":
            value = list(value) if isinstance(value, list | tuple) else [value]
            for h in value:
                if not (isinstance(h, TaskCall) and h.task.kind is Kind.HANDLER):
                    raise ConstraintError(f"handlers: expected handler calls, got {h!r}")
        elif key == "on_terminate":
            value = [value] if isinstance(value, TaskCall | tuple) else list(value)
            tasks = []
            for item in value:
                call, own = item if isinstance(item, tuple) and len(item) == 2 else (item, {})
                if not isinstance(call, TaskCall) or not isinstance(own, dict):
                    raise ConstraintError(
                        "on_terminate: expected task calls, or (call, {constraints}), "
                        f"got {item!r}"
                    )
                tasks.append((call, normalize(own) if own else {}))
            value = tasks
        elif key in ("label", "on") and (not isinstance(value, str) or not value):
            raise ConstraintError(f"{key}: expected a non-empty string, got {value!r}")
        out[key] = value
    if "disable_after" in out and "disable_for" not in out:
        raise ConstraintError("disable_after: needs disable_for (DISABLE FOR t AFTER event)")
    if "terminate_after" in out and "terminate_in" not in out:
        raise ConstraintError("terminate_after: needs terminate_in (TERMINATE IN t AFTER event)")
    return out


def merge(outer: dict[str, Any], inner: dict[str, Any]) -> dict[str, Any]:
    """Combine a block's constraints with a spawn's: lists add up, the inner value wins."""
    if not outer:
        return inner
    out = dict(outer)
    for key, value in inner.items():
        if key in _LISTS and key in out:
            out[key] = [*out[key], *value]
        else:
            out[key] = value
    return out


def _is_ref(r: Any) -> bool:
    return isinstance(r, Node | Tag | str)
