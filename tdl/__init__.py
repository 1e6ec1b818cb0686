"""tdl: a task-description executive in the spirit of TDL (Simmons and Apfelbaum, 1998).

Task trees of goals, commands, monitors and exception handlers, with TDL's
four-interval life cycle, temporal constraints, termination, suspension,
exceptions with handler search, and spawning of tasks on other agents over
the bus. See ``docs/tdl.md``.
"""

from tdl.constraints import (
    CHILD,
    PREVIOUS,
    SELF,
    THIS,
    Event,
    achieved,
    event,
    expanded,
    handled,
    started,
)
from tdl.context import Block, Continuation, TaskContext
from tdl.errors import (
    AgentUnavailable,
    ConstraintCycle,
    ConstraintError,
    RemoteFailure,
    TaskError,
    TaskException,
    TdlError,
    UnhandledFailure,
    UnknownTask,
)
from tdl.executive import Executive
from tdl.node import Node
from tdl.retry import retry
from tdl.tasks import Kind, TaskCall, TaskDef, command, find_task, goal, handler, monitor

__all__ = [
    "CHILD",
    "PREVIOUS",
    "SELF",
    "THIS",
    "AgentUnavailable",
    "Block",
    "ConstraintCycle",
    "ConstraintError",
    "Continuation",
    "Event",
    "Executive",
    "Kind",
    "Node",
    "RemoteFailure",
    "TaskCall",
    "TaskContext",
    "TaskDef",
    "TaskError",
    "TaskException",
    "TdlError",
    "UnhandledFailure",
    "UnknownTask",
    "achieved",
    "command",
    "event",
    "expanded",
    "find_task",
    "goal",
    "handled",
    "handler",
    "monitor",
    "retry",
    "started",
]
