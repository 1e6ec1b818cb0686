"""Errors of the executive, and task exceptions (TDL's EXCEPTION records).

Two families:

- :class:`TdlError` and subclasses: misuse of the executive (a constraint
  naming a task that does not exist, a cycle, an unknown task). Raised at the
  call that caused them.
- :class:`TaskException` and subclasses: failures *of tasks*, raised in task
  bodies (``raise`` or ``ctx.fail``), searched for a handler up the tree.
"""

from __future__ import annotations

import inspect
from typing import Any, ClassVar


class TdlError(Exception):
    """Misuse of the executive."""


class ConstraintError(TdlError, ValueError):
    """A constraint is malformed or names a task that does not exist."""


class ConstraintCycle(ConstraintError):
    """Constraints that wait on each other in a cycle: they could never be satisfied."""


class UnknownTask(TdlError, LookupError):
    """No task of that name is defined on this agent."""


class UnhandledFailure(TdlError):
    """A task failed and no handler took the exception; raised by ``Executive.run``.

    Attributes:
        exception: the task exception.
        chain: task names from the root to the failed node.
    """

    def __init__(self, exception: TaskException, chain: list[str]) -> None:
        self.exception = exception
        self.chain = chain
        super().__init__(
            f"unhandled {type(exception).__name__}{exception.data or ''} in " + " > ".join(chain)
        )


_EXCEPTIONS: dict[str, type[TaskException]] = {}


class TaskException(Exception):
    """Base of task exceptions: a named data record that can inherit from another.

    Declare fields as annotations (defaults as class attributes)::

        class GuardedMoveFailure(TaskException):
            distance_left: float

        raise GuardedMoveFailure(distance_left=0.4)   # or positionally

    A handler for a base class catches its subclasses. Exceptions cross agents
    by name and fields, so both agents must define the class.
    """

    fields: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        own = tuple(n for n in inspect.get_annotations(cls) if n != "fields")
        cls.fields = tuple(dict.fromkeys((*cls.fields, *own)))
        _EXCEPTIONS[exception_name(cls)] = cls

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if len(args) > len(self.fields):
            raise TypeError(
                f"{type(self).__name__} takes {len(self.fields)} fields, "
                f"got {len(args)} positional values"
            )
        values = dict(zip(self.fields, args))
        for k, v in kwargs.items():
            if k not in self.fields:
                raise TypeError(
                    f"{type(self).__name__} has no field {k!r} "
                    f"(fields: {', '.join(self.fields) or 'none'})"
                )
            if k in values:
                raise TypeError(f"{type(self).__name__}: field {k!r} given twice")
            values[k] = v
        for f in self.fields:
            if f not in values:
                if not hasattr(type(self), f):
                    raise TypeError(f"{type(self).__name__}: missing field {f!r}")
                values[f] = getattr(type(self), f)
        self.data: dict[str, Any] = values
        for k, v in values.items():
            setattr(self, k, v)
        super().__init__(*values.values())

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.data.items())
        return f"{type(self).__name__}({inner})"

    __str__ = __repr__


def exception_name(cls: type[TaskException]) -> str:
    """The name a task exception class travels under between agents."""
    return cls.__qualname__


def exception_class(name: str) -> type[TaskException] | None:
    """The task exception class of that name, if defined in this process."""
    return _EXCEPTIONS.get(name)


class TaskError(TaskException):
    """A Python exception raised in a task body, as a task exception (so handlers see it)."""

    error: str
    kind: str = "Exception"


class AgentUnavailable(TaskException):
    """A task was spawned on an agent that is not connected (within the agent timeout)."""

    agent: str
    task: str = ""


class RemoteFailure(TaskException):
    """A remote task failed with an exception this agent does not define."""

    name: str
    values: dict | None = None
