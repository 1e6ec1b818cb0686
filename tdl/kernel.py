"""The executive's kernel: runs task trees, with TDL's life cycle, constraints and exceptions.

:class:`Kernel` holds the agenda, the timers, the waiters and events, and is the only
code that changes a node's state, with its parts (mixins, a module each):
:mod:`tdl.binding` (constraints), :mod:`tdl.bodies` (what a body runs and yields),
:mod:`tdl.failures` (exceptions and their handlers), :mod:`tdl.termination`
(termination, suspension), :mod:`tdl.monitors`; each node kind's rules are
:mod:`tdl.rules`. :class:`tdl.Executive` is its public face, and the section "the
kernel's interface" is what :mod:`tdl.context` and :mod:`tdl.remote` call.

How it works. Each node's handling, expansion and execution intervals start
when their count of unmet conditions (``node.blocks``) drops to zero: the
implicit rules (an interval after the previous one of the same node; a
child's execution not before its parent's has started), the constraints
(each waits on an event of another node, or on a timer), and suspension.
Events are pushed to whoever waits on them; nothing polls. Work that crosses
from one node to another goes through a FIFO agenda, so a chain of ten
thousand serial tasks never recurses; the steps within one node follow each
other directly.

Per kind:

- goal (and exception handler): handling is instant; the body runs at the
  start of expansion and spawns children; expansion completes when the body
  is done and every child is expanded; execution starts (after the parent's
  has) without waiting for expansion (so a later side of a polygon can expand
  while an earlier one executes), unless ``expand_first``; it completes when
  expansion has and every child is achieved or otherwise finished.
- command: handling and expansion are instant; the body runs at the start of
  execution, which completes when the body does (or its continuation does).
- monitor: execution runs activations: one child node per period.

Timers read the clock of the bus module the executive is given (wall or
simulated time), or a wall clock when it runs without a bus.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from tdl import lifecycle as L
from tdl.binding import ConstraintBinding
from tdl.bodies import Bodies
from tdl.constraints import merge
from tdl.context import TaskContext
from tdl.errors import (
    ConstraintError,
    TdlError,
)
from tdl.failures import Failure, Failures
from tdl.monitors import Monitors
from tdl.node import Node
from tdl.tasks import TaskCall, TaskDef
from tdl.termination import Termination

H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION
_HANDLING_AND_EXPANSION = (1 << (X * 3)) - 1  # the bits of their events in ``node.awaited``


class Kernel(ConstraintBinding, Bodies, Failures, Termination, Monitors):
    """The kernel: the agenda, timers, waiters and events, and the only code that changes
    a node's state (with its parts: constraint binding, bodies, failures, termination,
    monitors). :class:`~tdl.Executive` is its public face."""

    def _process(self) -> None:
        agenda = self._agenda
        pop = agenda.popleft
        while agenda:
            fn, args = pop()
            fn(*args)

    def _wait(self, timeout: float) -> bool:
        """Wait for timers or messages; False if nothing at all can happen any more."""
        if self.bus is not None:
            self.bus.listen(timeout)
            return True
        timers = self._timers
        assert timers is not None
        deadline = timers.next_deadline()
        if deadline is None:
            return False
        delay = self.clock.wall_delay(deadline)
        if delay:
            time.sleep(min(delay, timeout) if timeout else delay)
        timers.fire_due(self.clock.now())
        return True

    def _later(self, delay: float, fn: Callable[..., Any], *args: Any) -> Any:
        """Run ``fn(*args)`` from the agenda after ``delay`` seconds of the clock."""

        def fire(timer: Any, now: float) -> None:
            self._agenda.append((fn, args))

        if self.bus is not None:
            return self.bus.call_later(max(0.0, delay), fire)
        assert self._timers is not None
        return self._timers.add(self.clock.now(), max(0.0, delay), fire, 1)

    def _node_timer(self, node: Node, delay: float, fn: Callable[..., Any], *args: Any) -> None:
        t = self._later(delay, fn, *args)
        if node.timers is None:
            node.timers = []
        node.timers.append(t)

    def _spawn(
        self,
        parent: Node | None,
        call: TaskCall,
        kw: dict[str, Any],
        ctx: TaskContext | None,
    ) -> Node:
        if not isinstance(call, TaskCall):
            raise TdlError(
                f"spawn takes a task call such as move(1.0), got {call!r}"
                + (" (did you forget the parentheses?)" if isinstance(call, TaskDef) else "")
            )
        declared = call.task.options.get("declared")
        if declared is not None:  # handlers and on_terminate given with the definition
            kw = merge(declared, kw)
        self._next_id += 1
        label = kw.get("label")
        node = Node(self._next_id, call, parent, label)
        previous = None
        if parent is not None:
            previous = parent.last_child
            if parent.children:
                parent.children.append(node)
            else:
                parent.children = [node]
            parent.last_child = node
            if label:
                if parent.labels is None:
                    parent.labels = {}
                parent.labels[label] = node
            if parent.state[E] != L.DONE:
                parent.exp_pending += 1
                node.in_exp = True
            parent.exec_pending += 1
            if parent.suspended:
                node.suspended = 1
                node.blocks[H] += 1
                node.blocks[E] += 1
                node.blocks[X] += 1
        else:
            self.roots.append(node)
        blocks = node.blocks
        blocks[H] += 1  # released from the agenda: the spawning body finishes first
        blocks[E] += 1  # own handling
        blocks[X] += 1  # own prerequisite: handling (goals) or expansion (others)
        if (
            parent is not None
            and parent.state[X] != L.RUNNING
            and parent.state[X] != L.DONE
            and node.rules.waits_for_parent
        ):
            blocks[X] += 1  # the parent's execution has to start first
        if node.rules.expands:
            node.exp_pending = 1
            node.exec_pending = 1
        if kw:
            node.constraints = kw
            if self._apply(node, kw, previous, ctx) and node.in_exp:
                # Its expansion waits on a sibling's execution, which cannot start before
                # the parent's: the parent's expansion does not wait for it (TDL: nested
                # serial blocks under EXPAND_FIRST run to completion, they do not deadlock).
                node.in_exp = False
                parent.exp_pending -= 1
        agent = kw.get("on") if kw else None
        if agent is not None and agent != self.agent:
            if self._remote is None:
                raise ConstraintError(f"on={agent!r}: this executive has no bus to reach agents")
            self._remote.stand_in(node, agent)
        # The spawning body finishes first: handling is released from the agenda,
        # for all the children a body spawns in one batch (one agenda entry).
        if self._fresh is None:
            self._fresh = []
            self._agenda.append((self._release_fresh, ()))
        self._fresh.append(node)
        return node

    def _release_fresh(self) -> None:
        fresh, self._fresh = self._fresh, None
        for node in fresh or ():
            self._unblock(node, H, now=True)

    def _add_waiter(self, target: Node, code: int, fn: Callable[..., Any], *args: Any) -> None:
        """Call ``fn(*args)`` when event ``code`` (interval * 3 + point) of ``target`` happens.

        ``node.waiters`` is a flat list ``[code, fn, args, code, fn, args, ...]``:
        one container per node instead of a dict of lists of pairs, because a large
        tree is otherwise dominated by the cyclic GC rescanning those small objects.
        """
        w = target.waiters
        if w is None:
            target.waiters = [code, fn, args]
        else:
            w += (code, fn, args)
        target.awaited |= 1 << code

    def _take_waiters(self, node: Node, code: int) -> list[tuple[Any, tuple[Any, ...]]]:
        """Remove and return the (fn, args) waiting on event ``code`` of ``node``."""
        w = node.waiters
        if not w or code not in w[::3]:
            return []
        hits = [(w[j + 1], w[j + 2]) for j in range(0, len(w), 3) if w[j] == code]
        rest = [x for j in range(0, len(w), 3) if w[j] != code for x in w[j : j + 3]]
        node.waiters = rest or None
        node.awaited &= ~(1 << code)
        return hits

    def _emit(self, node: Node, interval: int, point: int) -> None:
        """An event happened: tell the listeners, then run what waited for it.

        Callers on the hot path check ``node.waiters or self._listeners`` first.
        """
        for listener in self._listeners:  # the event first, then what it causes
            listener(node, interval, point)
        if node.waiters:
            for fn, args in self._take_waiters(node, interval * 3 + point):
                fn(*args)

    def _unblock(self, node: Node, interval: int, now: bool = False) -> None:
        """One condition of an interval is met; at zero the interval is enabled and starts.

        It starts from the agenda (so that a chain of tasks released one by
        the other never recurses), or ``now`` for the steps within one node.
        """
        blocks = node.blocks
        blocks[interval] -= 1
        if (
            blocks[interval] == 0
            and node.state[interval] == L.PENDING
            and not node.done
            and node.state[T] == L.ALIVE
        ):
            node.state[interval] = L.READY
            if self._listeners or node.awaited >> (interval * 3 + L.ENABLED) & 1:
                self._emit(node, interval, L.ENABLED)
            if node.remote is not None:
                node.remote.enabled(interval)  # the remote agent starts it
            elif now:
                self._start(node, interval)
            else:
                self._agenda.append((self._start_cb, (node, interval)))

    def _start(self, node: Node, interval: int) -> None:
        if node.state[interval] != L.READY or node.blocks[interval] or node.state[T] != L.ALIVE:
            return
        node.state[interval] = L.RUNNING
        if self._listeners or node.awaited >> (interval * 3 + L.ACTIVE) & 1:
            self._emit(node, interval, L.ACTIVE)
        rules = node.rules
        if interval == H:
            node.state[H] = L.DONE
            heard = self._listeners or node.awaited & _HANDLING_AND_EXPANSION
            if heard:
                self._emit(node, H, L.COMPLETED)
            elif rules.body and node.blocks[E] == 1:
                # Fast path (most leaves): nothing waits on this node's events and its
                # expansion waits only for its handling, so it is instant: skip the steps.
                node.blocks[E] = 0
                node.state[E] = L.DONE
                parent = node.parent
                if parent is not None and node.in_exp:
                    node.in_exp = False
                    parent.exp_pending -= 1
                    self._check_expansion(parent)
                self._unblock(node, X, now=True)
                return
            self._unblock(node, E, now=True)
            if rules.expands:
                self._unblock(node, X, now=True)
        elif interval == E:
            if rules.expands:
                self._run_body(node)
            else:
                self._finish_expansion(node)
        else:
            self._executions[rules.execution](node)

    def _release_children(self, node: Node) -> None:
        """A goal's (or handler's) execution: its children's may start."""
        for child in node.children:
            if not child.done and child.state[X] == L.PENDING:
                self._unblock(child, X)
        self._check_execution(node)

    def _finish_expansion(self, node: Node) -> None:
        node.state[E] = L.DONE
        if self._listeners or node.awaited >> (E * 3 + L.COMPLETED) & 1:
            self._emit(node, E, L.COMPLETED)
        parent = node.parent
        if parent is not None and node.in_exp:
            node.in_exp = False
            parent.exp_pending -= 1
            self._check_expansion(parent)
        if node.rules.expands:
            node.exec_pending -= 1
            if node.constraints and node.constraints.get("expand_first"):
                self._unblock(node, X, now=True)
            self._check_execution(node)
        else:
            self._unblock(node, X, now=True)

    def _check_expansion(self, node: Node) -> None:
        if (
            node.exp_pending == 0
            and node.state[E] == L.RUNNING
            and node.state[T] == L.ALIVE
            and not node.failed
        ):
            self._finish_expansion(node)

    def _check_execution(self, node: Node) -> None:
        if (
            node.exec_pending == 0
            and node.state[X] == L.RUNNING
            and node.state[T] == L.ALIVE
            and not node.failed
        ):
            self._finish_execution(node)

    def _finish_execution(self, node: Node) -> None:
        node.state[X] = L.DONE
        if self._listeners or node.awaited >> (X * 3 + L.COMPLETED) & 1:
            self._emit(node, X, L.COMPLETED)
        self._node_done(node)

    def _node_done(self, node: Node) -> None:
        """A node is finished (achieved, terminated, or failed and handled): tell its parent."""
        if node.done:
            return
        node.done = True
        if node.failure is not None:  # a handler is finished: the failure it took is dealt with
            self._agenda.append((self._settle, (node.failure,)))
        if node.timers:
            for t in node.timers:
                t.cancel()
            node.timers = None
        parent = node.parent
        if parent is None:
            return
        if node.in_exp:
            node.in_exp = False
            parent.exp_pending -= 1
            self._check_expansion(parent)
        parent.exec_pending -= 1
        self._check_execution(parent)
        if not self.persist and parent.state[T] == L.ALIVE:
            parent.children.remove(node)
            if parent.labels and node.label in parent.labels:
                del parent.labels[node.label]
            if parent.last_child is node:
                parent.last_child = parent.children[-1] if parent.children else None

    # ====================================================== the kernel's interface
    # What tdl.context (a task body's view) and tdl.remote (the bus link) may call:
    # every change of a node's state is made here, in this module. Not for task bodies.

    spawn_child = _spawn
    resolve = ConstraintBinding._resolve
    resolve_all = ConstraintBinding._resolve_all
    schedule = ConstraintBinding._schedule
    process = _process
    unblock = _unblock
    terminate_node = Termination._terminate
    fail_node = Failures._fail
    node_timer = _node_timer
    remote_terminated = Termination._remote_terminated
    trigger_activation = Monitors._trigger
    retry_failed = Failures._retry
    as_task_error = Bodies._as_task_error

    def name_group(self, parent: Node, label: str, members: list[Node]) -> None:
        """Name a block of ``parent``'s children (``ctx.block(label)``): a reference to
        ``label`` in its scope is to all of them."""
        if parent.groups is None:
            parent.groups = {}
        parent.groups[label] = list(members)

    def when(
        self, node: Node, interval: int, point: int, fn: Callable[..., Any], *args: Any
    ) -> None:
        """Call ``fn(*args)`` when ``node``'s event (interval, point) happens."""
        self._add_waiter(node, interval * 3 + point, fn, *args)

    def serve_root(self, call: TaskCall, label: str | None) -> Node:
        """A root run for another agent: each working interval waits for its go
        (:meth:`unblock`, from the spawning side's signals)."""
        node = self._spawn(None, call, {"label": label} if label else {}, None)
        for i in L.WORKING:
            node.blocks[i] += 1
        return node

    def mirror(self, node: Node, interval: int, point: int, result: Any = None) -> None:
        """A stand-in's remote task reported an event: the stand-in takes it as its own
        (its state stepped through the life-cycle table, what waits on it released)."""
        if node.done or node.state[T] != L.ALIVE or node.failed:
            return
        if point == L.ACTIVE:
            self._step(node, interval, L.START)
            self._emit(node, interval, L.ACTIVE)
            return
        if node.state[interval] == L.READY:  # started and finished over there at once
            self._step(node, interval, L.START)
        self._step(node, interval, L.FINISH)
        self._emit(node, interval, L.COMPLETED)
        goal_like = node.rules.expands
        if interval == H:
            self._unblock(node, E)
            if goal_like:
                self._unblock(node, X)
        elif interval == E:
            parent = node.parent
            if parent is not None and node.in_exp:
                node.in_exp = False
                parent.exp_pending -= 1
                self._check_expansion(parent)
            if not goal_like:
                self._unblock(node, X)
        else:
            node.result = result
            self._node_done(node)

    def _step(self, node: Node, interval: int, trigger: int) -> None:
        """Move an interval's state by ``trigger`` (lifecycle.TABLE); an illegal step is an
        error, as the life cycle says."""
        new = L.TABLE[interval][node.state[interval]][trigger]
        if new < 0:
            raise TdlError(
                f"{node.short_name}: {L.INTERVALS[interval]} cannot {L.TRIGGERS[trigger]} from "
                f"{L.WORKING_STATES[node.state[interval]] if interval != T else node.state[T]}"
            )
        node.state[interval] = new


__all__ = ["Failure", "Kernel"]
