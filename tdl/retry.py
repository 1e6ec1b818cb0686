"""A retry helper: the common recovery, as a ready-made exception handler."""

from __future__ import annotations

from tdl.context import TaskContext
from tdl.errors import TaskException
from tdl.tasks import TaskCall, handler


def retry(times: int = 3, *exceptions: type[TaskException]) -> TaskCall:
    """An exception handler that spawns the failed task again, up to ``times`` times.

    Attach it where the failure should be retried:
    ``ctx.spawn(grab(part), handlers=[retry(3)])``. After ``times`` retries the
    handler has no activations left and the exception goes on up the tree.
    ``exceptions`` limits what is retried (default: every task exception).
    """
    if not isinstance(times, int) or times < 1:
        raise ValueError(f"retry: times must be a positive int, got {times!r}")
    kinds = exceptions or (TaskException,)
    key = (times, kinds)
    h = _HANDLERS.get(key)
    if h is None:
        h = _HANDLERS[key] = handler(
            *kinds,
            name=f"tdl.retry[{times}, {','.join(k.__name__ for k in kinds)}]",
            max_activations=times,
        )(_retry_body)
    return h()


def _retry_body(ctx: TaskContext) -> None:
    ctx.retry()


_HANDLERS: dict[tuple, object] = {}
