"""The life cycle of a task node: four intervals, each a small state machine.

Every node has a handling, an expansion, an execution and a termination
interval (TDL's handling, planning, achieving and termination). The working
intervals go ``pending -> enabled -> active -> completed``, or are ``cut``
when the node is terminated or fails before they complete; termination goes
``alive -> terminating -> terminated``. Each step yields an event
(``enabled``, ``active``, ``completed``) that constraints can wait on.

The machines are defined with the ``transitions`` library (one
:class:`transitions.Machine` per interval kind, :data:`MACHINES`), which
validates them and can draw them. The executive does not run a
``transitions`` model per node: measured here, that runs about 2,000 tasks/s
with a Machine per task and 7,000/s with one shared Machine, against 40,000
leaves/s for py_trees; it would make the executive the bottleneck. It uses :data:`TABLE`,
compiled from the machines at import, so that a step is a list lookup and an
illegal step is still an error.
"""

from __future__ import annotations

from transitions import Machine

HANDLING, EXPANSION, EXECUTION, TERMINATION = 0, 1, 2, 3
INTERVALS = ("handling", "expansion", "execution", "termination")
WORKING = (HANDLING, EXPANSION, EXECUTION)

ENABLED, ACTIVE, COMPLETED = 0, 1, 2
POINTS = ("enabled", "active", "completed")

# States, as ints in the order of these names.
PENDING, READY, RUNNING, DONE, CUT = 0, 1, 2, 3, 4
WORKING_STATES = ("pending", "enabled", "active", "completed", "cut")
ALIVE, TERMINATING, TERMINATED = 0, 1, 2
TERMINATION_STATES = ("alive", "terminating", "terminated")

# Triggers.
ENABLE, START, FINISH, CUT_OFF = 0, 1, 2, 3
TRIGGERS = ("enable", "start", "finish", "cut")

# TDL's names for the states, for displays: handling is "handled", execution "achieved".
TDL_NAMES = {
    HANDLING: ("unhandled", "enabled", "handling", "handled", "cut"),
    EXPANSION: ("unexpanded", "enabled", "expanding", "expanded", "cut"),
    EXECUTION: ("unachieved", "enabled", "achieving", "achieved", "cut"),
    TERMINATION: ("alive", "terminating", "terminated"),
}


def _working_machine() -> Machine:
    return Machine(
        model=None,
        states=list(WORKING_STATES),
        initial="pending",
        auto_transitions=False,
        transitions=[
            {"trigger": "enable", "source": "pending", "dest": "enabled"},
            {"trigger": "start", "source": "enabled", "dest": "active"},
            {"trigger": "finish", "source": "active", "dest": "completed"},
            {"trigger": "cut", "source": ["pending", "enabled", "active"], "dest": "cut"},
        ],
    )


def _termination_machine() -> Machine:
    return Machine(
        model=None,
        states=list(TERMINATION_STATES),
        initial="alive",
        auto_transitions=False,
        transitions=[
            {"trigger": "start", "source": "alive", "dest": "terminating"},
            {"trigger": "finish", "source": "terminating", "dest": "terminated"},
        ],
    )


MACHINES: dict[int, Machine] = {
    HANDLING: _working_machine(),
    EXPANSION: _working_machine(),
    EXECUTION: _working_machine(),
    TERMINATION: _termination_machine(),
}


def _compile(machine: Machine, states: tuple[str, ...]) -> tuple[tuple[int, ...], ...]:
    """state x trigger -> next state (-1: not allowed), from a transitions Machine."""
    table = [[-1] * len(TRIGGERS) for _ in states]
    for trigger, event in machine.events.items():
        t = TRIGGERS.index(trigger)
        for source, transitions in event.transitions.items():
            (only,) = transitions  # deterministic machines: one transition per source
            table[states.index(source)][t] = states.index(only.dest)
    return tuple(tuple(row) for row in table)


TABLE: tuple[tuple[tuple[int, ...], ...], ...] = (
    _compile(MACHINES[HANDLING], WORKING_STATES),
    _compile(MACHINES[EXPANSION], WORKING_STATES),
    _compile(MACHINES[EXECUTION], WORKING_STATES),
    _compile(MACHINES[TERMINATION], TERMINATION_STATES),
)


def state_name(interval: int, state: int) -> str:
    """TDL's name of an interval's state (``handled``, ``achieving``, ``terminated``...)."""
    return TDL_NAMES[interval][state]


def parse_interval(name: str) -> int:
    """An interval from its name; TDL's ``planning`` and ``achieving`` are accepted.

    Raises:
        ValueError: not an interval name.
    """
    aliases = {"planning": EXPANSION, "achieving": EXECUTION, "achievement": EXECUTION}
    if name in aliases:
        return aliases[name]
    try:
        return INTERVALS.index(name)
    except ValueError:
        raise ValueError(
            f"unknown interval {name!r}: expected one of {', '.join(INTERVALS)}"
        ) from None
