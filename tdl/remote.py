"""Distributed TDL: spawning a task on another agent's executive over the bus.

The spawning agent keeps a stand-in node in its own tree; the task runs as a
root node on the other agent. The stand-in's constraints are evaluated where
they were written, on the spawning side: when one of its intervals is
enabled there, the task's agent is told to start it; the task's agent reports
every interval event back, and the stand-in mirrors it, so local constraints,
waits and parent-child rules see the remote task as if it were local.
Termination and suspension are forwarded. A failure that no handler takes on
the task's side is passed up and searched for on the spawning side, from the
stand-in up.

Arguments and results cross as msgpack, so they must be plain data (numbers,
strings, lists, dicts, bytes). Exceptions cross by class name and fields.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

import msgpack

import ipc
from tdl import lifecycle as L
from tdl.errors import (
    AgentUnavailable,
    ConstraintError,
    RemoteFailure,
    TaskError,
    TaskException,
    UnknownTask,
    exception_class,
    exception_name,
)
from tdl.messages import NodeEvent, Report, Signal, SpawnAck, SpawnTask
from tdl.tasks import find_task

if TYPE_CHECKING:
    from ipc import Envelope
    from tdl.executive import Executive, Failure
    from tdl.node import Node

log = logging.getLogger("tdl.remote")
H, E, X, T = L.HANDLING, L.EXPANSION, L.EXECUTION, L.TERMINATION


_MESSAGE_KEY = "__ipc_message__"  # a bus message inside a task's result or arguments


def _message(obj: Any) -> Any:
    """msgpack's hook for what it cannot pack: a declared bus message, by its codec."""
    try:
        spec = ipc.spec_of(obj)
    except (TypeError, ipc.MessageError, KeyError):
        raise TypeError(f"can not serialize {type(obj).__name__!r}") from None
    return {_MESSAGE_KEY: spec.name, "payload": spec.encode(obj)}


def _revive(obj: dict) -> Any:
    name = obj.get(_MESSAGE_KEY) if len(obj) == 2 else None
    if name is None:
        return obj
    cls = ipc.lookup(name)
    return obj if cls is None else ipc.spec_of(cls).decode(obj["payload"])


def _pack(value: Any, what: str) -> bytes:
    try:
        return msgpack.packb(value, use_bin_type=True, default=_message)
    except (TypeError, ValueError) as exc:
        raise ConstraintError(f"{what} must be plain data to cross agents: {exc}") from None


def _unpack(data: bytes) -> Any:
    """What :func:`_pack` packed, bus messages revived as themselves."""
    return msgpack.unpackb(data, raw=False, object_hook=_revive)


class StandIn:
    """The spawning side's view of a remote task (``node.remote``)."""

    def __init__(self, link: RemoteLink, node: Node, agent: str) -> None:
        self.link, self.node, self.agent = link, node, agent
        self.ref = f"{link.ex.agent}/{node.id}"
        self.sent = False
        self.attempts = 0
        self.pending: list[Signal] = []
        self.suspended = False

    def send_spawn(self) -> None:
        call = self.node.call
        msg = SpawnTask(
            self.ref,
            call.task.name,
            _pack([list(call.args), call.kwargs], "task arguments"),
            self.node.label or "",
            self.suspended,
        )
        self.link.bus.query_notify(
            msg, self._acked, to=self.agent, timeout=10.0, on_error=self._not_acked
        )

    def _acked(self, ack: Any, env: Any) -> None:
        self.sent = True
        if self.node.done or self.node.state[T] != L.ALIVE:  # ended while the spawn was in flight
            self.link.send(self.agent, Signal(self.ref, "terminate"))
            return
        for s in self.pending:
            self.link.send(self.agent, s)
        self.pending.clear()

    def _not_acked(self, exc: Exception) -> None:
        # Connected but not yet subscribed (it is starting up): ask again.
        self.attempts += 1
        if "does not handle" in str(exc) and self.attempts < 20_000 and not self.node.done:
            self.send_spawn()
        else:
            self.link._lost(self, f"the spawn was not taken: {exc}")

    def _signal(self, what: str, interval: int = 0) -> None:
        s = Signal(self.ref, what, interval)
        if self.sent:
            self.link.send(self.agent, s)
        else:
            self.pending.append(s)

    def enabled(self, interval: int) -> None:
        self._signal("enable", interval)

    def terminate(self) -> bool:
        if not self.sent:
            return False  # nothing started over there
        self._signal("terminate")
        return True

    def suspend(self, on: bool) -> None:
        self.suspended = on
        self._signal("suspend" if on else "unsuspend")


class Served:
    """The task's side: a root node run for another agent (``node.served``)."""

    def __init__(self, link: RemoteLink, node: Node, ref: str, spawner: str) -> None:
        self.link, self.node, self.ref, self.spawner = link, node, ref, spawner
        ex = link.ex
        for interval in L.WORKING:
            for point in (L.ACTIVE, L.COMPLETED):
                ex.when(node, interval, point, self.report, interval, point)
        ex.when(node, T, L.COMPLETED, self.report, T, L.COMPLETED)

    def report(self, interval: int, point: int) -> None:
        node = self.node
        if interval == T:
            if node.state[T] == L.TERMINATED and not node.failed:
                self.link.send(self.spawner, Report(self.ref, "terminated"))
            self.link.served.pop(self.ref, None)
            return
        state = node.state[interval]
        if state == L.CUT or (point == L.COMPLETED and state != L.DONE):
            return  # released (terminated or failed), not a real event
        result = b""
        if interval == X and point == L.COMPLETED:
            try:
                result = _pack(node.result, "a remote task's result")
            except ConstraintError as exc:
                log.warning("%s: %s; sending None", self.link.ex.agent, exc)
                result = _pack(None, "")
            self.link.served.pop(self.ref, None)
        self.link.send(self.spawner, Report(self.ref, "event", interval, point, result))

    def pass_up(self, failure: Failure) -> None:
        exc = failure.exception
        try:
            data = _pack(exc.data, "exception fields")
        except ConstraintError:
            data = _pack({k: repr(v) for k, v in exc.data.items()}, "")
        self.link.send(
            self.spawner, Report(self.ref, "failed", exception=exception_name(type(exc)), data=data)
        )
        self.link.served.pop(self.ref, None)


class RemoteLink:
    """One executive's end of distributed TDL: its stand-ins and the tasks it serves."""

    def __init__(self, ex: Executive) -> None:
        self.ex = ex
        self.bus = ex.bus
        self.stand_ins: dict[str, StandIn] = {}
        self.served: dict[str, Node] = {}
        self.waiting: dict[str, list[StandIn]] = {}
        self.bus.subscribe(SpawnTask, self._on_spawn)
        self.bus.subscribe(Signal, self._on_signal)
        self.bus.subscribe(Report, self._on_report)
        self.bus.on_connect(self._on_connect)
        self.bus.on_disconnect(self._on_disconnect)

    def send(self, agent: str, msg: Any) -> None:
        self.bus.publish(msg, to=agent)

    # ------------------------------------------------------ spawning side

    def stand_in(self, node: Node, agent: str) -> None:
        s = StandIn(self, node, agent)
        node.remote = s
        self.stand_ins[s.ref] = s
        _pack([list(node.call.args), node.call.kwargs], f"on={agent!r}: the task arguments")
        if self.bus.is_connected(agent):
            s.send_spawn()
            return
        self.waiting.setdefault(agent, []).append(s)
        self.ex.node_timer(node, self.ex.agent_timeout, self._give_up, s)

    def _give_up(self, s: StandIn) -> None:
        if s.sent or s.node.done:
            return
        waiting = self.waiting.get(s.agent, [])
        if s in waiting:
            waiting.remove(s)
        self._lost(s, f"agent {s.agent!r} is not connected (waited {self.ex.agent_timeout} s)")

    def _lost(self, s: StandIn, why: str) -> None:
        self.stand_ins.pop(s.ref, None)
        node = s.node
        log.warning("%s: %s: %s", self.ex.agent, node.short_name, why)
        if node.state[T] == L.TERMINATING:
            self.ex.remote_terminated(node)
        else:
            self.ex.fail_node(node, AgentUnavailable(s.agent, node.name))
        self.ex.process()

    def _on_connect(self, agent: str) -> None:
        for s in self.waiting.pop(agent, []):
            if not s.node.done and s.node.state[T] == L.ALIVE:
                s.send_spawn()

    def _on_disconnect(self, agent: str) -> None:
        for s in [s for s in self.stand_ins.values() if s.agent == agent and s.sent]:
            self._lost(s, f"agent {agent!r} disconnected")
        for ref, node in list(self.served.items()):
            if ref.split("/", 1)[0] == agent:
                self.served.pop(ref, None)
                self.ex.terminate_node(node)  # orphaned: its spawner is gone
        self.ex.process()

    def _on_report(self, r: Report, env: Envelope) -> None:
        s = self.stand_ins.get(r.ref)
        if s is None:
            return
        ex, node = self.ex, s.node
        if r.what == "event":
            self._mirror(node, r)
        elif r.what == "terminated":
            self.stand_ins.pop(r.ref, None)
            if node.state[T] == L.TERMINATING:
                ex.remote_terminated(node)
            else:
                ex.terminate_node(node)
        elif r.what == "failed":
            self.stand_ins.pop(r.ref, None)
            ex.fail_node(node, self._exception(r))
        else:  # error
            self.stand_ins.pop(r.ref, None)
            ex.fail_node(node, TaskError(r.exception, kind="RemoteError"))
        ex.process()

    def _exception(self, r: Report) -> TaskException:
        data = _unpack(r.data) if r.data else {}
        cls = exception_class(r.exception)
        if cls is None:
            return RemoteFailure(r.exception, data)
        try:
            return cls(**data)
        except TypeError:
            return RemoteFailure(r.exception, data)

    def _mirror(self, node: Node, r: Report) -> None:
        result = None
        if r.interval == X and r.point == L.COMPLETED:
            result = _unpack(r.result) if r.result else None
            self.stand_ins.pop(r.ref, None)
        self.ex.mirror(node, r.interval, r.point, result)

    # -------------------------------------------------------- task's side

    def _on_spawn(self, m: SpawnTask, env: Envelope) -> SpawnAck:
        ex = self.ex
        if m.ref in self.served:
            return SpawnAck(m.ref)  # asked again: already allocated
        try:
            task = find_task(m.task)
        except UnknownTask:
            self.send(
                env.sender,
                Report(m.ref, "error", exception=f"unknown task {m.task!r} on agent {ex.agent!r}"),
            )
            return SpawnAck(m.ref)
        args, kwargs = _unpack(m.args)
        node = ex.serve_root(task(*args, **kwargs), m.label or None)
        node.served = Served(self, node, m.ref, env.sender)
        self.served[m.ref] = node
        if m.suspended:
            ex.suspend(node)
        ex.process()
        return SpawnAck(m.ref)

    def _on_signal(self, s: Signal, env: Envelope) -> None:
        node = self.served.get(s.ref)
        if node is None:
            return
        ex = self.ex
        if s.what == "enable":
            ex.unblock(node, s.interval)
        elif s.what == "terminate":
            ex.terminate_node(node)
        elif s.what == "suspend":
            ex.suspend(node)
        elif s.what == "unsuspend":
            ex.unsuspend(node)
        ex.process()

    # ----------------------------------------------------------- viewers

    def publish_event(self, node: Node, interval: int, point: int) -> None:
        self.bus.publish(
            NodeEvent(
                self.ex.agent,
                node.id,
                node.parent.id if node.parent else 0,
                node.name,
                node.label or "",
                L.INTERVALS[interval],
                L.POINTS[point] if point >= 0 else "failed",
                node.status,
                self.ex.clock.now(),
            )
        )
