"""The executive: runs task trees on one agent, with TDL's life cycle, constraints and
exceptions. :class:`Executive` is the public face; the work is the kernel's
(:mod:`tdl.kernel` and its parts: :mod:`tdl.binding`, :mod:`tdl.bodies`,
:mod:`tdl.failures`, :mod:`tdl.termination`, :mod:`tdl.monitors`, :mod:`tdl.rules`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

from ipc import WallClock
from ipc.timers import TimerQueue
from tdl import lifecycle as L
from tdl.constraints import normalize
from tdl.errors import (
    TdlError,
    UnhandledFailure,
)
from tdl.kernel import Failure, Kernel
from tdl.node import Node
from tdl.tasks import TaskCall


class Executive(Kernel):
    """Runs task trees.

    Args:
        bus: an :class:`ipc.Module` to run on: its clock and timers, queries
            from commands, life-cycle events (``publish_events``), and spawning
            on other agents (``on=``). None: a local executive on a wall clock.
        name: this agent's name for ``on=`` (default: the bus module's name).
        persist: keep finished nodes in the tree for inspection (default).
            False drops finished subtrees, for long runs.
        publish_events: publish every life-cycle event on the bus
            (``tdl.NodeEvent``) for viewers and logs.
        agent_timeout: seconds to wait for an agent named by ``on=`` to be
            connected before the spawn fails with ``AgentUnavailable``.
        strict: a constraint whose label names no task is an error
            (``ConstraintError``, failing the spawning task). By default, as in TDL,
            it is a no-op whose events count as having happened, with a warning
            logged and kept in the node's :attr:`~tdl.Node.warnings`.
    """

    def __init__(
        self,
        bus: Any = None,
        *,
        name: str | None = None,
        persist: bool = True,
        publish_events: bool = False,
        agent_timeout: float = 2.0,
        strict: bool = False,
    ) -> None:
        self.bus = bus
        self.agent = name or (bus.name if bus is not None else "local")
        self.clock = bus.clock if bus is not None else WallClock()
        self.persist = persist
        self.agent_timeout = agent_timeout
        self.strict = strict
        # What this agent's tasks share, by name (a leader's world state, a user's map):
        # given to every task as ``ctx.resources``, rather than kept in module globals.
        self.resources: dict[str, Any] = {}
        self.roots: list[Node] = []
        self.failures: list[Failure] = []
        self._agenda: deque[tuple[Callable[..., Any], tuple[Any, ...]]] = deque()
        self._next_id = 0
        self._listeners: list[Callable[[Node, int, int], None]] = []
        self._timers = TimerQueue() if bus is None else None
        self._remote: Any = None
        # Bound once: a bound method made per use is one more object for the GC.
        self._start_cb = self._start
        self._unblock_cb = self._unblock
        # What starting a node's execution does, by its rules' ``execution`` (a table:
        # tdl.rules.EXECUTIONS), bound once.
        self._executions = {
            "children": self._release_children,
            "body": self._run_body,
            "activations": self._start_monitor,
        }
        self._fresh: list[Node] | None = None  # spawned, handling not yet released
        if bus is not None:
            from tdl.remote import RemoteLink

            self._remote = RemoteLink(self)
            # What a handler put on the agenda leaves before the module reports idle: a
            # lockstep step cannot close between the two (the planner's spawns did).
            bus.hold_idle_while(lambda: bool(self._agenda))
            if publish_events:
                self._listeners.append(self._remote.publish_event)

    def spawn(self, call: TaskCall, **constraints: Any) -> Node:
        """Spawn a top-level task (a root of its own tree) with constraints.

        Raises:
            ConstraintError: a constraint is malformed or names an unknown task.
            TdlError: ``call`` is not a task call.
        """
        return self._spawn(None, call, normalize(constraints), None)

    def run(
        self, call: TaskCall | None = None, *, timeout: float | None = None, **constraints: Any
    ) -> Node | None:
        """Spawn ``call`` (if given) and run until it is finished (else until all roots are).

        Args:
            call: the task to run.
            timeout: wall seconds; then :class:`TdlError` is raised (the tree is left as is).

        Returns:
            The root node of ``call``.

        Raises:
            UnhandledFailure: the task failed and no handler took the exception.
            TdlError: the timeout passed, or nothing is left that could finish the tree.
        """
        root = self.spawn(call, **constraints) if call is not None else None
        done = (lambda: root.done) if root is not None else self.idle
        self.run_until(done, timeout=timeout)
        if root is not None:
            self.raise_failure(root)
        return root

    def raise_failure(self, root: Node) -> None:
        """Raise :class:`UnhandledFailure` if the tree of ``root`` failed with no handler."""
        if root.failed:
            failure = next((f for f in self.failures if f.node.root is root), None)
            if failure is not None:
                raise UnhandledFailure(failure.exception, failure.chain)

    def run_until(self, condition: Callable[[], bool], *, timeout: float | None = None) -> None:
        """Run the agenda, timers and (with a bus) messages until ``condition()`` is true."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not condition():
            if self._agenda:
                self._process()
                continue
            if deadline is not None and time.monotonic() >= deadline:
                raise TdlError(f"timed out after {timeout} s; tree:\n{self.dump()}")
            remaining = 0.05 if deadline is None else min(0.05, deadline - time.monotonic())
            if not self._wait(max(0.0, remaining)):
                raise TdlError(
                    f"agent {self.agent!r}: nothing left to do, but the run is not finished "
                    f"(waiting on something that cannot happen); tree:\n{self.dump()}"
                )

    def step(self, timeout: float = 0.0) -> None:
        """Do what is due (agenda, timers, bus messages), waiting at most ``timeout`` for it."""
        if not self._agenda:
            self._wait(timeout)
        self._process()

    def run_agenda(self) -> int:
        """Do what is on the agenda now, without waiting on the bus, and return how many
        items that was: for a loop that services the executive's module itself
        (:func:`ipc.serve`, with this as its ``tick``)."""
        n = len(self._agenda)
        if n:
            self._process()
        return n

    def dispatch(self, until: Callable[[], bool] | None = None) -> None:
        """Serve forever (or until ``until()``): an agent that runs tasks others spawn on it."""
        while until is None or not until():
            self.step(0.05)

    def idle(self) -> bool:
        """Whether every root is finished."""
        return all(r.done for r in self.roots)

    def terminate(self, node: Node) -> None:
        """Terminate a task and its whole subtree (now)."""
        self._terminate(node)
        self._process()

    def suspend(self, node: Node) -> None:
        """Hold a subtree: its nodes cannot start an interval until :meth:`unsuspend`."""
        self._suspend(node, +1)

    def unsuspend(self, node: Node) -> None:
        """Release a subtree held by :meth:`suspend`."""
        self._suspend(node, -1)

    def on_event(self, listener: Callable[[Node, str, str], None]) -> None:
        """Call ``listener(node, interval, point)`` on every life-cycle event."""
        self._listeners.append(
            lambda n, i, p: listener(n, L.INTERVALS[i], L.POINTS[p] if p >= 0 else "failed")
        )

    def now(self) -> float:
        """The executive's clock."""
        return self.clock.now()

    def dump(self, node: Node | None = None) -> str:
        """The tree (or one subtree) as indented text, one node a line with its state."""
        from tdl.display import dump

        return dump(self.roots if node is None else [node])

    def to_dot(self, node: Node | None = None) -> str:
        """The tree (or one subtree) in Graphviz DOT."""
        from tdl.display import to_dot

        return to_dot(self.roots if node is None else [node])


__all__ = ["Executive", "Failure"]
