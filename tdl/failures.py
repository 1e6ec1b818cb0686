"""Failures (a kernel part): a task exception's way up the tree, and its handlers."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from tdl import lifecycle as L
from tdl.errors import (
    TaskError,
    TaskException,
    TdlError,
)
from tdl.node import Node

log = logging.getLogger("tdl")
H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION


@dataclass
class Failure:
    """A task exception on its way up the tree (or, at the root, unhandled)."""

    node: Node
    exception: TaskException
    tried: set[int]
    replaced_by: Node | None = None
    # Ancestors between the failed node and the handler's node: held from
    # completing while the handler runs, so that nothing above moves on early.
    holds: list[Node] = field(default_factory=list)
    settled: bool = False

    @property
    def chain(self) -> list[str]:
        return self.node.path()


class _Bypass(Exception):
    """Raised by ``ctx.bypass()`` inside a handler: pass the exception to the next handler."""


class Failures:
    """Fails nodes and searches for their handlers (part of the kernel)."""

    def _fail(self, node: Node, exc: TaskException) -> None:
        if node.done or node.failed or node.state[T] != L.ALIVE:
            return
        node.failed = True
        node.exception = exc
        for listener in self._listeners:
            listener(node, X, -1)
        self._stop_subtree(node)
        # A failing handler keeps the failure it took unsettled: what waits on the task
        # that failed first waits until the whole chain of handlers is over (TDL); it is
        # settled when this handler's node is finished (_node_done).
        self._raise(Failure(node, exc, set()), node)

    def _raise(self, failure: Failure, start: Node | None) -> None:
        """Find a handler for ``failure`` from ``start`` up; run it, or report at the root."""
        exc = failure.exception
        n = start
        while n is not None:
            if n.handlers and n.state[T] == L.ALIVE and not n.done:
                for h in n.handlers:
                    key = id(h)
                    if key in failure.tried or not isinstance(exc, h.task.options["exceptions"]):
                        continue
                    limit = h.task.options.get("max_activations")
                    if n.handler_uses is None:
                        n.handler_uses = {}
                    if limit is not None and n.handler_uses.get(key, 0) >= limit:
                        continue
                    n.handler_uses[key] = n.handler_uses.get(key, 0) + 1
                    failure.tried.add(key)
                    self._hold(failure, n)
                    hnode = self._spawn(n, h, {}, None)
                    hnode.failure = failure  # read by ctx.exception / ctx.failed
                    return
            n = n.parent
        root = failure.node.root
        if root.served is not None:
            root.failed = True
            self._settle(failure)
            root.served.pass_up(failure)  # the spawning agent searches on, from its stand-in
            self._abandon(root, failure.exception)
            return
        self._unhandled(failure)

    def _unhandled(self, failure: Failure) -> None:
        self.failures.append(failure)
        log.error(
            "%s: unhandled %r in %s", self.agent, failure.exception, " > ".join(failure.chain)
        )
        root = failure.node.root
        root.failed = True  # first: settling must not let the root complete as achieved
        self._settle(failure)
        self._abandon(root, failure.exception)

    def _abandon(self, root: Node, exc: TaskException) -> None:
        """A tree whose failure nobody handled: stop all of it; the root is failed."""
        if root.done:
            return
        root.failed = True
        root.exception = exc
        self._stop_subtree(root)
        self._release(root)
        self._node_done(root)

    def _hold(self, failure: Failure, attached: Node) -> None:
        self._unhold(failure)
        a = failure.node.parent
        while a is not None and a is not attached:
            a.exec_pending += 1
            failure.holds.append(a)
            a = a.parent

    def _unhold(self, failure: Failure) -> None:
        holds, failure.holds = failure.holds, []
        for a in holds:
            a.exec_pending -= 1
            self._check_execution(a)

    def _settle(self, failure: Failure) -> None:
        """The failure has been dealt with: the failed node is finished; what it held goes on."""
        if failure.settled:
            return
        failure.settled = True
        self._settle_node(failure)
        self._unhold(failure)

    def _settle_node(self, failure: Failure) -> None:
        node = failure.node
        if node.settled:
            return
        node.settled = True
        if failure.replaced_by is not None:
            # What waited on the failed node waits on its replacement now, or is
            # released at once if the replacement got there already.
            new, w = failure.replaced_by, node.waiters or []
            node.waiters = None
            node.awaited = 0
            for j in range(0, len(w), 3):
                code, fn, args = w[j], w[j + 1], w[j + 2]
                if self._happened(new, code // 3, code % 3):
                    fn(*args)
                else:
                    self._add_waiter(new, code, fn, *args)
        else:
            self._release(node)
        self._node_done(node)

    def _bypass(self, hnode: Node) -> None:
        failure = hnode.failure
        if failure is None:
            self._fail(hnode, TaskError("ctx.bypass() outside an exception handler"))
            return
        hnode.failure = None  # this handler no longer owns it
        attached = hnode.parent
        self._terminate(hnode)
        self._raise(failure, attached)

    def _retry(self, hnode: Node) -> Node:
        failure = hnode.failure
        if failure is None:
            raise TdlError("ctx.retry() is for exception handlers")
        old = failure.node
        keep = {
            k: v for k, v in (old.constraints or {}).items() if k in ("label", "on", "on_terminate")
        }
        declared = old.task.options.get("declared") or {}
        if "on_terminate" in keep and "on_terminate" in declared:  # the new spawn adds them
            mine = [t for t in keep["on_terminate"] if t not in declared["on_terminate"]]
            keep["on_terminate"] = mine
        new = self._spawn(old.parent, old.call, keep, None)
        new.handlers = old.handlers
        if old.handler_uses is None:
            old.handler_uses = {}
        new.handler_uses = old.handler_uses  # activations count across retries
        failure.replaced_by = new
        return new
