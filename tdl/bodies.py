"""Running bodies (a kernel part): a task's body, what it may yield, and its end."""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from tdl import lifecycle as L
from tdl.constraints import Event
from tdl.context import Continuation, Query, Sleep, TaskContext
from tdl.errors import (
    TaskError,
    TaskException,
    TdlError,
)
from tdl.failures import _Bypass
from tdl.node import Node
from tdl.tasks import TaskCall

log = logging.getLogger("tdl")
H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION


class Bodies:
    """Runs task bodies and waits on what they yield (part of the kernel)."""

    def _run_body(self, node: Node) -> None:
        ctx = TaskContext(self, node)
        call = node.call
        try:
            result = call.task.body(ctx, *call.args, **call.kwargs)
        except _Bypass:
            self._bypass(node)
            return
        except TaskException as exc:
            self._fail(node, exc)
            return
        except TdlError as exc:
            self._fail(node, self._as_task_error(node, exc))
            return
        except Exception as exc:
            self._fail(node, self._as_task_error(node, exc))
            return
        if call.task.is_generator:
            node.body = (result, ctx)
            self._advance(node, None, None)
        elif ctx.continuation is None:
            self._body_done(node, result)

    def _as_task_error(self, node: Node, exc: BaseException) -> TaskError:
        log.error("%s: task %s raised %r", self.agent, " > ".join(node.path()), exc, exc_info=exc)
        return TaskError(f"{type(exc).__name__}: {exc}", kind=type(exc).__name__)

    def _advance(self, node: Node, value: Any, error: BaseException | None) -> None:
        """Resume a generator body with the value it waited for (or an exception)."""
        if node.body is None or node.done or node.failed or node.state[T] != L.ALIVE:
            return
        gen, ctx = node.body
        try:
            waited = gen.throw(error) if error is not None else gen.send(value)
        except StopIteration as stop:
            node.body = None
            self._body_done(node, stop.value)
            return
        except _Bypass:
            node.body = None
            self._bypass(node)
            return
        except TaskException as exc:
            node.body = None
            self._fail(node, exc)
            return
        except Exception as exc:
            node.body = None
            self._fail(node, self._as_task_error(node, exc))
            return
        try:
            self._wait_on(node, ctx, waited)
        except TdlError as exc:
            self._agenda.append((self._advance, (node, None, exc)))

    def _wait_on(self, node: Node, ctx: TaskContext, waited: Any) -> None:
        if ctx.waits:
            extra, ctx.waits = ctx.waits, None
            waited = [*extra, waited] if waited is not None else extra
        if waited is None:
            self._agenda.append((self._advance, (node, None, None)))
            return
        wait = _WAITS.get(type(waited))
        if wait is None:  # a subclass of a waitable
            wait = next((w for t, w in _WAITS.items() if isinstance(waited, t)), None)
        if wait is None:
            raise TdlError(
                f"a body yielded {waited!r}: it can yield a task call, a node, a list of them, "
                f"ctx.sleep(s), an event, or ctx.query(msg)"
            )
        wait(self, node, ctx, waited)

    def _wait_call(self, node: Node, ctx: TaskContext, call: TaskCall) -> None:
        child = ctx.spawn(call)
        self._when_finished(child, lambda: self._advance(node, child.result, None))

    def _wait_node(self, node: Node, ctx: TaskContext, waited: Node) -> None:
        self._when_finished(waited, lambda: self._advance(node, waited.result, None))

    def _wait_all(self, node: Node, ctx: TaskContext, waited: list | tuple) -> None:
        nodes = [ctx.spawn(w) if isinstance(w, TaskCall) else w for w in waited]
        for w in nodes:
            if not isinstance(w, Node):
                raise TdlError(f"a body can wait on tasks, got {w!r} in a list")
        if not nodes:
            self._agenda.append((self._advance, (node, [], None)))
            return
        left = [len(nodes)]

        def one_done() -> None:
            left[0] -= 1
            if left[0] == 0:
                self._advance(node, [n.result for n in nodes], None)

        for w in nodes:
            self._when_finished(w, one_done)

    def _wait_sleep(self, node: Node, ctx: TaskContext, waited: Sleep) -> None:
        self._node_timer(node, waited.seconds, self._advance, node, self.clock.now(), None)

    def _wait_event(self, node: Node, ctx: TaskContext, waited: Event) -> None:
        target = self._resolve(node, waited.ref, node.last_child, ctx, "yield event")
        if target is None:
            raise TdlError(f"yield {waited!r}: no such task")
        self._on_event(target, waited, self._advance, node, None, None)

    def _wait_query(self, node: Node, ctx: TaskContext, waited: Query) -> None:
        self._query(node, waited)

    def _when_finished(self, target: Node, fn: Callable[[], None]) -> None:
        if target.done:
            self._agenda.append((fn, ()))
            return
        # Achieved, or terminated: whichever comes first; failures settle as terminations.
        fired = [False]

        def once() -> None:
            if not fired[0]:
                fired[0] = True
                fn()

        self._add_waiter(target, X * 3 + L.COMPLETED, self._schedule, once)
        self._add_waiter(target, T * 3 + L.COMPLETED, self._schedule, once)

    def _query(self, node: Node, q: Query) -> None:
        if self.bus is None:
            raise TdlError("ctx.query needs an executive on a bus")
        from ipc import QueryError

        def reply(msg: Any, env: Any) -> None:
            self._agenda.append((self._advance, (node, msg, None)))

        def error(exc: QueryError) -> None:
            self._agenda.append((self._advance, (node, None, exc)))

        try:
            self.bus.query_notify(
                q.message, reply, to=q.to, timeout=q.timeout, on_error=error, direct=q.direct
            )
        except QueryError as exc:  # asked directly: central's word comes at once
            error(exc)

    def _body_done(self, node: Node, result: Any) -> None:
        node.result = result
        if node.failed or node.state[T] != L.ALIVE:
            return
        if node.rules.expands:
            node.exp_pending -= 1
            self._check_expansion(node)
        else:  # a command (a monitor's activations are commands)
            self._finish_execution(node)

    def complete(self, continuation: Continuation, result: Any = None) -> None:
        """Complete a postponed command (TDL's resume): see ``ctx.postpone()``."""
        self._agenda.append((self._body_done, (continuation.node, result)))
        self._process()

    def fail_task(self, continuation: Continuation, exc: TaskException) -> None:
        """Fail a postponed command with ``exc``."""
        self._agenda.append((self._fail, (continuation.node, exc)))
        self._process()


_WAITS: dict[type, Callable[[Any, Node, TaskContext, Any], None]] = {
    TaskCall: Bodies._wait_call,
    Node: Bodies._wait_node,
    list: Bodies._wait_all,
    tuple: Bodies._wait_all,
    Sleep: Bodies._wait_sleep,
    Event: Bodies._wait_event,
    Query: Bodies._wait_query,
}
