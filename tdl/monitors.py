"""Monitors (a kernel part): activations, by period or when activated, and triggers."""

from __future__ import annotations

from tdl import lifecycle as L
from tdl.errors import (
    TdlError,
)
from tdl.node import Node
from tdl.tasks import Kind, TaskDef

H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION


class Monitors:
    """Runs monitors' activations (part of the kernel)."""

    def _start_monitor(self, node: Node) -> None:
        opts = dict(node.task.options)
        if node.constraints:
            for k in ("period", "max_activations", "max_triggers"):
                if k in node.constraints:
                    opts[k] = node.constraints[k]
        node.result = opts
        if opts.get("period"):
            self._activate(node, polled=True)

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


def _activation_task(monitor: TaskDef) -> TaskDef:
    act = monitor.options.get("_activation")
    if act is None:
        act = TaskDef(
            f"{monitor.name}.activation", Kind.COMMAND, monitor.body, monitor.is_generator, {}
        )
        monitor.options["_activation"] = act
    return act
