"""Defining tasks: goals, commands, monitors and exception handlers, as decorated functions.

::

    @command
    def move(ctx, distance: float):           # a leaf that acts on the world
        ...

    @goal
    def square(ctx, side: float):             # expands into children
        for _ in range(4):
            ctx.spawn(move(side), serial=PREVIOUS)

    @monitor(period=0.1, max_triggers=1)      # a recurring task: one activation per period
    def watch(ctx, limit: float):
        ...

    @handler(GuardedMoveFailure)              # handles an exception (or a subclass)
    def recover(ctx, retreat: float):
        ctx.exception.distance_left ...

Calling a task, ``move(1.0)``, runs nothing: it returns a :class:`TaskCall`
to spawn (``ctx.spawn(move(1.0), ...)``, or ``yield move(1.0)`` to spawn and
wait). A body is a function of ``(ctx, *args)``; it may be a generator that
yields what it waits for (see :class:`tdl.TaskContext`).
"""

from __future__ import annotations

import enum
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tdl.errors import TaskException, UnknownTask


class Kind(enum.Enum):
    GOAL = "goal"
    COMMAND = "command"
    MONITOR = "monitor"
    HANDLER = "handler"


_TASKS: dict[str, TaskDef] = {}


@dataclass(eq=False)
class TaskDef:
    """A defined task: its kind, body and defaults. Call it to make a :class:`TaskCall`."""

    name: str
    kind: Kind
    body: Callable[..., Any]
    is_generator: bool
    options: dict[str, Any] = field(default_factory=dict)
    rules: Any = None  # its kind's tdl.rules.Rules, looked up once (by the first Node)

    def __call__(self, *args: Any, **kwargs: Any) -> TaskCall:
        return TaskCall(self, args, kwargs)

    def __repr__(self) -> str:
        return f"<{self.kind.value} {self.name}>"

    def __get__(self, obj: Any, owner: type | None = None) -> TaskDef:
        # A task is the same from a class as from a module (no binding to an instance);
        # being a descriptor also makes documentation tools (pdoc, inspect.isroutine)
        # show it as the function it reads as, with its signature and docstring.
        return self


@dataclass(eq=False, slots=True)
class TaskCall:
    """A task with its arguments, ready to be spawned."""

    task: TaskDef
    args: tuple[Any, ...]
    kwargs: dict[str, Any]

    def __repr__(self) -> str:
        parts = [repr(a) for a in self.args] + [f"{k}={v!r}" for k, v in self.kwargs.items()]
        return f"{self.task.name}({', '.join(parts)})"


def _define(
    fn: Callable[..., Any], kind: Kind, name: str | None, options: dict[str, Any]
) -> TaskDef:
    if not callable(fn):
        raise TypeError(f"@{kind.value} decorates a function, got {fn!r}")
    params = list(inspect.signature(fn).parameters)
    if not params:
        raise TypeError(
            f"task {fn.__qualname__}: the body takes the task context first: "
            f"def {fn.__name__}(ctx, ...)"
        )
    task_name = name or f"{fn.__module__}.{fn.__qualname__}"
    old = _TASKS.get(task_name)
    if old is not None and old.body.__code__ is not getattr(fn, "__code__", None):
        raise TypeError(f"task name {task_name!r} is already defined by {old.body!r}")
    td = TaskDef(task_name, kind, fn, inspect.isgeneratorfunction(fn), options)
    # What a caller sees: the body's own signature without the context (a call makes a
    # TaskCall), its docstring and its name, as inspect.signature() and help() show them.
    sig = inspect.signature(fn)
    td.__signature__ = sig.replace(  # type: ignore[attr-defined]
        parameters=list(sig.parameters.values())[1:], return_annotation=TaskCall
    )
    td.__doc__ = fn.__doc__
    td.__name__, td.__qualname__ = fn.__name__, fn.__qualname__  # type: ignore[attr-defined]
    td.__module__ = fn.__module__
    _TASKS[task_name] = td
    return td


def _decorator(
    kind: Kind,
    fn: Callable[..., Any] | None,
    name: str | None,
    handlers: Any = None,
    on_terminate: Any = None,
    **options: Any,
):
    declared = {
        k: v for k, v in (("handlers", handlers), ("on_terminate", on_terminate)) if v is not None
    }
    if declared:
        from tdl.constraints import normalize  # (it imports this module)

        # With the definition (TDL declares handlers and ON TERMINATE in the task's own
        # definition): checked now, attached at every spawn before the spawn's own.
        options["declared"] = normalize(declared)
    if fn is not None:
        return _define(fn, kind, name, options)
    return lambda f: _define(f, kind, name, options)


def goal(
    fn: Callable[..., Any] | None = None,
    *,
    name: str | None = None,
    handlers: Any = None,
    on_terminate: Any = None,
) -> Any:
    """Define a goal: a task whose body spawns children (it expands into a subtree).

    A goal is achieved when its body has returned and its whole subtree is achieved.
    ``handlers`` and ``on_terminate``, declared here, are attached to every spawn of it
    (before the spawn's own: a spawn's handlers are tried first).
    """
    return _decorator(Kind.GOAL, fn, name, handlers, on_terminate)


def command(
    fn: Callable[..., Any] | None = None,
    *,
    name: str | None = None,
    handlers: Any = None,
    on_terminate: Any = None,
) -> Any:
    """Define a command: a leaf that acts on the world.

    It is achieved when its body returns, or, if the body yields (waits on a
    query, a time, an event), when the generator finishes; or, if it
    postpones, when the continuation completes it. ``handlers`` and
    ``on_terminate`` as for :func:`goal`.
    """
    return _decorator(Kind.COMMAND, fn, name, handlers, on_terminate)


def monitor(
    fn: Callable[..., Any] | None = None,
    *,
    name: str | None = None,
    period: float | None = None,
    max_activations: int | None = None,
    max_triggers: int | None = None,
    handlers: Any = None,
    on_terminate: Any = None,
) -> Any:
    """Define a polling monitor: its body runs every ``period`` seconds, each run a child node.

    The body calls ``ctx.trigger()`` when what it watches for happens. The
    monitor is achieved after ``max_activations`` runs or ``max_triggers``
    triggers (whichever first); without either it runs until terminated.
    Spawn-time keywords of the same names override these defaults.
    """
    for key, v in (("max_activations", max_activations), ("max_triggers", max_triggers)):
        if v is not None and (not isinstance(v, int) or v < 1):
            raise ValueError(f"monitor {key} must be a positive int, got {v!r}")
    if period is not None and period <= 0:
        raise ValueError(f"monitor period must be > 0 s, got {period!r}")
    return _decorator(
        Kind.MONITOR,
        fn,
        name,
        handlers,
        on_terminate,
        period=period,
        max_activations=max_activations,
        max_triggers=max_triggers,
    )


def handler(
    *exceptions: type[TaskException], name: str | None = None, max_activations: int | None = None
) -> Callable[[Callable[..., Any]], TaskDef]:
    """Define an exception handler for the given task exceptions (and their subclasses).

    Attach it with ``ctx.spawn(task(...), handlers=[recover(...)])`` or
    ``ctx.add_handler(recover(...))``. It runs as a new child of the node it
    is attached to, with ``ctx.exception`` and ``ctx.failed`` set; it can
    recover, ``ctx.retry()`` the failed task, or ``ctx.bypass()`` to pass the
    exception to the next handler up. It is tried only while it has
    activations left (``max_activations``; None: any number).
    """
    if not exceptions:
        exceptions = (TaskException,)
    for e in exceptions:
        if not (isinstance(e, type) and issubclass(e, TaskException)):
            raise TypeError(f"@handler takes TaskException subclasses, got {e!r}")
    return lambda f: _define(
        f, Kind.HANDLER, name, {"exceptions": exceptions, "max_activations": max_activations}
    )


def find_task(name: str) -> TaskDef:
    """The task defined under ``name`` in this process.

    Raises:
        UnknownTask: nothing is defined under that name.
    """
    try:
        return _TASKS[name]
    except KeyError:
        raise UnknownTask(f"no task named {name!r} is defined here") from None
