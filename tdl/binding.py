"""Constraint binding (a kernel part): what a ref names, and the waits a constraint makes."""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from typing import Any

from tdl import lifecycle as L
from tdl.constraints import CHILD, PREVIOUS, THIS, Event, normalize
from tdl.context import TaskContext
from tdl.errors import (
    ConstraintCycle,
    ConstraintError,
)
from tdl.node import Node

log = logging.getLogger("tdl")
H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION
# ordering constraint -> (the interval it holds, the interval of the other task it waits for)
_ORDERING = {
    "serial": (H, X),
    "sequential_handling": (H, H),
    "sequential_expansion": (E, E),
    "sequential_execution": (X, X),
}


class ConstraintBinding:
    """Binds constraints to the events and timers they wait on (part of the kernel)."""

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
            for s in _scopes(scope or node.parent):
                if s.labels and ref in s.labels and s.labels[ref] is not node:
                    return s.labels[ref]
            for root in self.roots:
                if root.label == ref and root is not node:
                    return root
            # TDL refers to a task by its name, too: the latest spawn of it in scope.
            for s in _scopes(scope or node.parent):
                for child in reversed(s.children):
                    if child is not node and ref in (child.short_name, child.name):
                        return child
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
            for s in _scopes(scope or node.parent):  # a labelled block: all of its tasks
                if s.groups and ref in s.groups:
                    return [n for n in s.groups[ref] if n is not node]
        if isinstance(ref, str) and ref.endswith("[.]"):
            stem = ref[:-3]
            for s in _scopes(scope or node.parent):
                found = [
                    n
                    for label, n in (s.labels or {}).items()
                    if n is not node and _is_iteration(label, stem)
                ]
                if found:
                    return found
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


def _scopes(start: Node | None) -> Iterator[Node]:
    """Where a ref is looked up: ``start``, then each of its ancestors."""
    while start is not None:
        yield start
        start = start.parent


def _is_iteration(label: str, stem: str) -> bool:
    """Whether ``label`` is ``stem[i]`` for a whole number i (TDL's ``stem[.]``)."""
    return (
        label.startswith(stem + "[") and label.endswith("]") and label[len(stem) + 1 : -1].isdigit()
    )


def until_needs_execution(until: Any, blocked: int) -> bool:
    """Whether a ``disable_until`` event is an execution event blocking an earlier interval."""
    return isinstance(until, Event) and until.interval == X and blocked != X
