"""The executive: runs task trees on one agent, with TDL's life cycle, constraints and exceptions.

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

import logging
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ipc import WallClock
from ipc.timers import TimerQueue
from tdl import lifecycle as L
from tdl.constraints import CHILD, PREVIOUS, THIS, Event, merge, normalize
from tdl.context import Continuation, Query, Sleep, TaskContext
from tdl.errors import (
    ConstraintCycle,
    ConstraintError,
    TaskError,
    TaskException,
    TdlError,
    UnhandledFailure,
)
from tdl.node import Node
from tdl.tasks import Kind, TaskCall, TaskDef

log = logging.getLogger("tdl")

H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION
_HANDLING_AND_EXPANSION = (1 << (X * 3)) - 1  # the bits of their events in ``node.awaited``
# ordering constraint -> (the interval it holds, the interval of the other task it waits for)
_ORDERING = {
    "serial": (H, X),
    "sequential_handling": (H, H),
    "sequential_expansion": (E, E),
    "sequential_execution": (X, X),
}
_ACTIVE_AT = 1  # waiter code offsets: interval * 3 + point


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


class Executive:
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
        self._fresh: list[Node] | None = None  # spawned, handling not yet released
        if bus is not None:
            from tdl.remote import RemoteLink

            self._remote = RemoteLink(self)
            if publish_events:
                self._listeners.append(self._remote.publish_event)

    # ============================================================ public API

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

    # ============================================================= the loop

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

    # ============================================================== spawning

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

    def _resolve(
        self,
        node: Node,
        ref: Any,
        previous: Node | None,
        ctx: TaskContext | None,
        key: str,
        scope: Node | None = None,
    ) -> Node | None:
        """The node a ref names, for a constraint of ``node`` (labels are looked up in
        ``scope``, by default the spawning task, then its ancestors)."""
        if isinstance(ref, Node):
            return ref
        if ref is PREVIOUS:
            return previous
        if ref is THIS:
            return node.parent if ctx is not None else None
        if ref is CHILD:
            return node
        if isinstance(ref, str):
            scope = scope or node.parent
            scope_start = scope
            while scope is not None:
                if scope.labels and ref in scope.labels and scope.labels[ref] is not node:
                    return scope.labels[ref]
                scope = scope.parent
            for root in self.roots:
                if root.label == ref and root is not node:
                    return root
            # TDL refers to a task by its name, too: the latest spawn of it in scope.
            s = scope_start
            while s is not None:
                for child in reversed(s.children):
                    if child is not node and ref in (child.short_name, child.name):
                        return child
                s = s.parent
            return self._unknown(node, ref, key)
        raise ConstraintError(f"{key}: cannot refer to {ref!r}")

    def _resolve_all(
        self,
        node: Node,
        ref: Any,
        previous: Node | None,
        ctx: TaskContext | None,
        key: str,
        scope: Node | None = None,
    ) -> list[Node]:
        """Every node a ref names: a list of refs, all of them; ``"name[.]"`` (TDL's
        wildcard), every iteration labelled ``name[i]`` in the nearest scope that has one;
        otherwise the one node (or none) :meth:`_resolve` gives."""
        if isinstance(ref, list | tuple):
            return [n for r in ref for n in self._resolve_all(node, r, previous, ctx, key, scope)]
        if isinstance(ref, str):
            s = scope or node.parent
            while s is not None:  # a labelled block: all of its tasks
                if s.groups and ref in s.groups:
                    return [n for n in s.groups[ref] if n is not node]
                s = s.parent
        if isinstance(ref, str) and ref.endswith("[.]"):
            stem = ref[:-3]
            s = scope or node.parent
            while s is not None:
                found = [
                    n
                    for label, n in (s.labels or {}).items()
                    if n is not node and _is_iteration(label, stem)
                ]
                if found:
                    return found
                s = s.parent
            self._unknown(node, ref, key)
            return []
        target = self._resolve(node, ref, previous, ctx, key, scope)
        return [target] if target is not None else []

    def _unknown(self, node: Node, ref: str, key: str) -> None:
        """A label (or name) that names no task: TDL's no-op (or strict mode's error)."""
        home = node.parent
        where = home.short_name if home is not None else "the top level"
        said = f"{key}: no task labelled {ref!r} in {where} or above"
        if self.strict:
            raise ConstraintError(said)
        # TDL: a constraint on a task never spawned is a no-op whose events count as
        # having happened. Kept visible: a typo in a label is otherwise silent.
        said += " (taken as done, as TDL does)"
        log.warning("%s: %s: %s", self.agent, node.short_name, said)
        if node.warned is None:
            node.warned = []
        node.warned.append(said)
        return None

    def _apply(
        self, node: Node, kw: dict[str, Any], previous: Node | None, ctx: TaskContext | None
    ) -> bool:
        """Apply the constraints; returns whether the node's handling or expansion waits on
        a sibling's execution (so on its parent's: see :meth:`_spawn`)."""
        after_execution = False
        for key, value in kw.items():
            ordering = _ORDERING.get(key)
            if ordering is None:
                continue
            interval, t_interval = ordering
            for ref in value:
                # None of them (PREVIOUS of the first spawn): nothing to wait for.
                for target in self._resolve_all(node, ref, previous, ctx, key):
                    if target is node:
                        raise ConstraintCycle(f"{key}: {node.short_name} cannot wait on itself")
                    self._block_on(node, interval, target, t_interval, L.COMPLETED)
                    if t_interval == X and interval != X and target.parent is node.parent:
                        after_execution = True
        if len(kw) == 1 and next(iter(kw)) in _ORDERING:
            return after_execution  # the common case (serial=PREVIOUS...): nothing else
        d_interval = kw.get("disable_interval", H)
        until = kw.get("disable_until")
        if until is not None:
            targets = self._block_until(node, d_interval, until, previous, ctx, "disable_until")
            if until_needs_execution(until, d_interval) and any(
                t.parent is node.parent for t in targets
            ):
                after_execution = True
        if "disable_for" in kw:
            node.blocks[d_interval] += 1
            after = kw.get("disable_after")
            release = (self._unblock, node, d_interval)
            if after is None:
                self._node_timer(node, kw["disable_for"], *release)
            else:
                targets = self._event_targets(
                    node, after, previous, ctx, "disable_after", blocked=d_interval
                )
                self._on_events(targets, after, self._timer_then, node, kw["disable_for"], release)
        at = kw.get("terminate_at")
        if at is not None:
            if isinstance(at, Event):
                targets = self._event_targets(node, at, previous, ctx, "terminate_at")
                self._on_events(targets, at, self._terminate, node)
            else:
                self._node_timer(node, at - self.clock.now(), self._terminate, node)
        if "terminate_in" in kw:
            after = kw.get("terminate_after")
            if after is None:
                self._node_timer(node, kw["terminate_in"], self._terminate, node)
            else:
                targets = self._event_targets(node, after, previous, ctx, "terminate_after")
                release = (self._terminate, node)
                self._on_events(targets, after, self._timer_then, node, kw["terminate_in"], release)
        if kw.get("expand_first") and node.rules.expands:
            node.blocks[X] += 1  # released when its expansion completes
        if kw.get("delay_expansion") and node.rules.expands:
            node.blocks[E] += 1
            self._add_waiter(node, X * 3 + L.ENABLED, self._unblock, node, E)
        handlers = kw.get("handlers")
        if handlers:
            node.handlers = handlers[::-1]  # the most recently attached is tried first
        if node.rules.polls:
            start = kw.get("activate_at")
            if start is not None:
                self._block_until(node, X, start, previous, ctx, "activate_at")
            if "activate_in" in kw:
                node.blocks[X] += 1
                self._node_timer(node, kw["activate_in"], self._unblock, node, X)
        return after_execution

    def _event_targets(
        self,
        node: Node,
        ev: Event,
        previous: Node | None,
        ctx: TaskContext | None,
        key: str,
        blocked: int | None = None,
    ) -> list[Node]:
        """The nodes an event names (a group: all of them); ``blocked``: the interval of
        ``node`` that waits on it.

        A task's interval may wait on an earlier interval of its own (TDL's ``disable
        execution until SELF handling enabled``); on the same or a later one it would
        wait forever: that is a cycle."""
        targets = self._resolve_all(node, ev.ref, previous, ctx, key)
        if node in targets and blocked is not None and ev.interval != T and ev.interval >= blocked:
            raise ConstraintCycle(
                f"{key}: {node.short_name}: its {L.INTERVALS[blocked]} cannot wait on its own "
                f"{L.INTERVALS[ev.interval]} (which comes after it: a cycle)"
            )
        return targets

    def _block_until(
        self,
        node: Node,
        interval: int,
        until: Any,
        previous: Node | None,
        ctx: TaskContext | None,
        key: str,
    ) -> list[Node]:
        """Block ``interval`` until an event (of every node it names) or a time; returns
        the event's nodes."""
        if isinstance(until, Event):
            targets = self._event_targets(node, until, previous, ctx, key, blocked=interval)
            for target in targets:
                self._block_on(node, interval, target, until.interval, until.point)
            return targets
        node.blocks[interval] += 1
        self._node_timer(node, until - self.clock.now(), self._unblock, node, interval)
        return []

    def _happened(self, target: Node, interval: int, point: int) -> bool:
        s = target.state[interval]
        if interval == T:
            return s >= point  # alive 0, terminating 1 (active), terminated 2 (completed)
        if target.failed and not target.settled:
            return False  # wait: its handler may replace it
        if s == L.CUT or target.done:
            return True  # it never will: the constraint is released
        return s >= (L.READY, L.RUNNING, L.DONE)[point]

    def _block_on(
        self, node: Node, interval: int, target: Node, t_interval: int, point: int
    ) -> None:
        if self._happened(target, t_interval, point):
            return
        node.blocks[interval] += 1
        self._add_waiter(target, t_interval * 3 + point, self._unblock_cb, node, interval)

    def _on_event(self, target: Node | None, ev: Event, fn: Callable[..., Any], *args: Any) -> None:
        # No target (PREVIOUS of a first spawn, a label naming no task): in TDL its event
        # counts as having happened.
        if target is None or self._happened(target, ev.interval, ev.point):
            self._agenda.append((fn, args))
        else:
            self._add_waiter(target, ev.interval * 3 + ev.point, self._schedule, fn, *args)

    def _on_events(
        self, targets: list[Node], ev: Event, fn: Callable[..., Any], *args: Any
    ) -> None:
        """``fn(*args)`` once the event has happened for every target (none: at once)."""
        if len(targets) <= 1:
            self._on_event(targets[0] if targets else None, ev, fn, *args)
            return
        left = [len(targets)]

        def one() -> None:
            left[0] -= 1
            if left[0] == 0:
                self._agenda.append((fn, args))

        for target in targets:
            self._on_event(target, ev, one)

    def _schedule(self, fn: Callable[..., Any], *args: Any) -> None:
        self._agenda.append((fn, args))

    def _timer_then(self, node: Node, delay: float, release: tuple[Any, ...]) -> None:
        self._node_timer(node, delay, *release)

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

    def constrain(self, node: Node, ref_scope: Node | None = None, **constraints: Any) -> None:
        """Add constraints to a task already spawned (TDL's stand-alone constraint statement).

        Only intervals that have not started yet are affected.

        Raises:
            ConstraintCycle: the new constraint would make tasks wait on each other.
        """
        kw = normalize(constraints)
        for key in (
            "serial",
            "sequential_handling",
            "sequential_expansion",
            "sequential_execution",
        ):
            for ref in kw.get(key, ()):
                target = self._resolve(node, ref, None, None, key)
                if target is not None and self._depends_on(target, node):
                    raise ConstraintCycle(
                        f"{key}: {node.short_name} would wait on {target.short_name}, "
                        f"which already waits on it"
                    )
        self._apply(node, kw, None, None)
        self._process()

    def _depends_on(self, a: Node, b: Node) -> bool:
        """Whether ``a`` waits (directly or not) on an event of ``b``."""
        seen: set[int] = set()
        stack = [b]
        while stack:
            n = stack.pop()
            if n is a:
                return True
            if id(n) in seen or not n.waiters:
                continue
            seen.add(id(n))
            for args in n.waiters[2::3]:
                if args and isinstance(args[0], Node):
                    stack.append(args[0])
        return False

    # ============================================================ intervals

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
            elif rules.execution == "body" and node.blocks[E] == 1:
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
        elif rules.execution == "children":
            for child in node.children:
                if not child.done and child.state[X] == L.PENDING:
                    self._unblock(child, X)
            self._check_execution(node)
        elif rules.execution == "body":
            self._run_body(node)
        else:
            self._start_monitor(node)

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

    # ================================================================ bodies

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

    # What a body may yield: one entry per waitable type (see _WAITS below the class).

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

        self.bus.query_notify(q.message, reply, to=q.to, timeout=q.timeout, on_error=error)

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

    # ============================================================== monitors

    def _start_monitor(self, node: Node) -> None:
        opts = dict(node.task.options)
        if node.constraints:
            for k in ("period", "max_activations", "max_triggers"):
                if k in node.constraints:
                    opts[k] = node.constraints[k]
        node.result = opts
        if opts.get("period"):
            self._activate(node, polled=True)
        # Without a period it is not polling: TDL activates it only when told to
        # (ctx.activate), and it runs until terminated or its limits are reached.

    def activate(self, node: Node) -> None:
        """Run one activation of a monitor now (TDL's explicit ACTIVATE); before its
        execution has started, as soon as it starts.

        Raises:
            TdlError: ``node`` is not a monitor.
        """
        if not node.rules.polls:
            raise TdlError(f"activate: {node.short_name} is not a monitor")
        if node.state[X] == L.RUNNING:
            self._agenda.append((self._activate, (node,)))
        elif node.state[X] in (L.PENDING, L.READY):
            self._add_waiter(node, X * 3 + L.ACTIVE, self._schedule, self._activate, node)
        self._process()

    def _activate(self, node: Node, polled: bool = False) -> None:
        if node.done or node.state[T] != L.ALIVE or node.failed:
            return
        opts = node.result
        if opts.get("_closed"):
            return
        node.activations += 1
        activation = _activation_task(node.task)
        child = self._spawn(node, activation(*node.call.args, **node.call.kwargs), {}, None)
        child.label = f"activation[{node.activations}]"
        limit = opts.get("max_activations")
        if limit is not None and node.activations >= limit:
            self._close_monitor(node)  # done when the last activation is
        elif polled:
            self._node_timer(node, opts["period"], self._activate, node, True)

    def _close_monitor(self, node: Node) -> None:
        opts = node.result
        if not opts.get("_closed"):
            opts["_closed"] = True
            if node.timers:
                for t in node.timers:
                    t.cancel()
                node.timers = None
            node.exec_pending -= 1
            self._check_execution(node)

    def _trigger(self, node: Node) -> None:
        """``ctx.trigger()`` in a monitor activation: count it against MAXIMUM TRIGGER."""
        monitor = node.parent
        if monitor is None or not monitor.rules.polls:
            raise TdlError("ctx.trigger() is for monitor bodies")
        monitor.triggers += 1
        limit = monitor.result.get("max_triggers")
        if limit is not None and monitor.triggers >= limit:
            self._close_monitor(monitor)

    # ============================================================ termination

    def _terminate(self, node: Node) -> None:
        if node.done or node.state[T] != L.ALIVE:
            return
        if node.failed:  # terminated while awaiting its handler: that settles it
            node.settled = True
        node.state[T] = L.TERMINATING
        if self._listeners or node.awaited >> (T * 3 + L.ACTIVE) & 1:
            self._emit(node, T, L.ACTIVE)
        self._stop_body(node)
        live = [c for c in node.children if not c.done]
        node.term_pending = len(live)
        if node.remote is not None and node.remote.terminate():
            node.term_pending += 1  # the remote agent confirms
        for child in live:
            self._terminate(child)
        if node.term_pending == 0:
            self._finish_termination(node)

    def _stop_body(self, node: Node) -> None:
        if node.timers:
            for t in node.timers:
                t.cancel()
            node.timers = None
        if node.body is not None:
            gen, _ = node.body
            node.body = None
            try:
                gen.close()
            except Exception as exc:  # a body's cleanup failing must not stop termination
                log.warning("%s: closing the body of %s raised %r", self.agent, node, exc)

    def _finish_termination(self, node: Node) -> None:
        if node.state[T] == L.TERMINATED:
            return
        # TDL spawns a task's ON TERMINATE only if the task had started (its handling).
        started = node.state[H] in (L.RUNNING, L.DONE)
        node.state[T] = L.TERMINATED
        for i in L.WORKING:
            if node.state[i] != L.DONE:
                node.state[i] = L.CUT
        if self._listeners or node.awaited >> (T * 3 + L.COMPLETED) & 1:
            self._emit(node, T, L.COMPLETED)
        self._release(node)
        parent = node.parent
        if parent is not None and parent.state[T] == L.TERMINATING:
            parent.term_pending -= 1
            if parent.term_pending == 0:
                self._finish_termination(parent)
        after = node.constraints.get("on_terminate") if node.constraints and started else None
        if after:  # before telling the parent, so that it waits for these too
            alive = parent is not None and parent.state[T] == L.ALIVE and not parent.done
            for call, own in after:
                self._spawn(parent if alive else None, call, dict(own), None)
        self._node_done(node)

    def _release(self, node: Node) -> None:
        """Fire the waiters of events that will never happen now."""
        w = node.waiters
        node.waiters = None
        node.awaited = 0
        if w:
            entries = sorted(range(0, len(w), 3), key=lambda j: w[j])  # in event order
            for j in entries:
                w[j + 1](*w[j + 2])

    def _remote_terminated(self, node: Node) -> None:
        node.term_pending -= 1
        if node.term_pending <= 0:
            self._finish_termination(node)

    # ============================================================ suspension

    def _suspend(self, node: Node, delta: int) -> None:
        for n in node.walk():
            if n.done or (delta < 0 and n.suspended == 0):
                continue
            n.suspended += delta
            if n.remote is not None:
                n.remote.suspend(delta > 0)
            for i in L.WORKING:
                if n.state[i] in (L.PENDING, L.READY):
                    if delta > 0:
                        n.blocks[i] += 1
                    else:
                        self._agenda.append((self._resume_interval, (n, i)))
        self._process()

    def _resume_interval(self, node: Node, interval: int) -> None:
        if node.state[interval] == L.READY:
            node.blocks[interval] -= 1
            if node.blocks[interval] == 0:
                self._start(node, interval)
        else:
            self._unblock(node, interval)

    # ============================================================ exceptions

    def _fail(self, node: Node, exc: TaskException) -> None:
        if node.done or node.failed or node.state[T] != L.ALIVE:
            return
        node.failed = True
        node.exception = exc
        for listener in self._listeners:
            listener(node, X, -1)
        self._stop_body(node)
        for child in node.children:
            if not child.done:
                self._terminate(child)
        for i in L.WORKING:
            if node.state[i] != L.DONE:
                node.state[i] = L.CUT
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
        self._stop_body(root)
        for child in root.children:
            if not child.done:
                self._terminate(child)
        for i in L.WORKING:
            if root.state[i] != L.DONE:
                root.state[i] = L.CUT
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

    # ====================================================== the kernel's interface
    # What tdl.context (a task body's view) and tdl.remote (the bus link) may call:
    # every change of a node's state is made here, in this module. Not for task bodies.

    spawn_child = _spawn
    resolve = _resolve
    resolve_all = _resolve_all
    schedule = _schedule
    process = _process
    unblock = _unblock
    terminate_node = _terminate
    fail_node = _fail
    node_timer = _node_timer
    remote_terminated = _remote_terminated
    trigger_activation = _trigger
    retry_failed = _retry
    as_task_error = _as_task_error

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


# What a body may yield, and how the executive waits on it (a new waitable: one entry).
_WAITS: dict[type, Callable[[Executive, Node, TaskContext, Any], None]] = {
    TaskCall: Executive._wait_call,
    Node: Executive._wait_node,
    list: Executive._wait_all,
    tuple: Executive._wait_all,
    Sleep: Executive._wait_sleep,
    Event: Executive._wait_event,
    Query: Executive._wait_query,
}


def _is_iteration(label: str, stem: str) -> bool:
    """Whether ``label`` is ``stem[i]`` for a whole number i (TDL's ``stem[.]``)."""
    return (
        label.startswith(stem + "[") and label.endswith("]") and label[len(stem) + 1 : -1].isdigit()
    )


def until_needs_execution(until: Any, blocked: int) -> bool:
    """Whether a ``disable_until`` event is an execution event blocking an earlier interval."""
    return isinstance(until, Event) and until.interval == X and blocked != X


def _activation_task(monitor: TaskDef) -> TaskDef:
    act = monitor.options.get("_activation")
    if act is None:
        act = TaskDef(
            f"{monitor.name}.activation", Kind.COMMAND, monitor.body, monitor.is_generator, {}
        )
        monitor.options["_activation"] = act
    return act


__all__ = ["Executive", "Failure"]
