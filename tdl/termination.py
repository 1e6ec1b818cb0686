"""Termination and suspension (a kernel part)."""

from __future__ import annotations

import logging

from tdl import lifecycle as L
from tdl.node import Node

log = logging.getLogger("tdl")
H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION


class Termination:
    """Terminates and suspends subtrees (part of the kernel)."""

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

    def _cut(self, node: Node) -> None:
        """Every working interval of ``node`` not completed is cut: it never will be."""
        for i in L.WORKING:
            if node.state[i] != L.DONE:
                node.state[i] = L.CUT

    def _stop_subtree(self, node: Node) -> None:
        """A node that fails (or whose tree is abandoned): its body stopped, its live
        children terminated, its intervals cut."""
        self._stop_body(node)
        for child in node.children:
            if not child.done:
                self._terminate(child)
        self._cut(node)

    def _finish_termination(self, node: Node) -> None:
        if node.state[T] == L.TERMINATED:
            return
        # TDL spawns a task's ON TERMINATE only if the task had started (its handling).
        started = node.state[H] in (L.RUNNING, L.DONE)
        node.state[T] = L.TERMINATED
        self._cut(node)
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
