"""What a task body gets as ``ctx``: spawning, constraints, waiting, failing, and its node.

A body is ``def body(ctx, *args)``. If it is a generator it may ``yield``
what it waits for, without blocking the agenda (TDL's postpone/resume, in
Python's own form)::

    child = yield move(1.0)              # spawn and wait until achieved; its result
    results = yield [a(), b()]           # spawn both, wait for both
    yield ctx.sleep(0.5)                 # seconds on the executive's clock
    reply = yield ctx.query(GetPose("r1"), to="simulator")   # a bus query
    yield achieved("grab")               # an event of another task

A plain (non-generator) command can also ``ctx.postpone()`` and be
completed later by whoever holds the continuation.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from tdl import lifecycle as L
from tdl.constraints import THIS, merge, normalize
from tdl.errors import ConstraintError, TaskException, TdlError
from tdl.tasks import Kind

if TYPE_CHECKING:
    from tdl.executive import Executive
    from tdl.node import Node
    from tdl.tasks import TaskCall


_NO_CONSTRAINTS: dict[str, Any] = {}


@dataclass(frozen=True, slots=True)
class Sleep:
    """Yielded by a body: resume after ``seconds`` of the executive's clock."""

    seconds: float


@dataclass(frozen=True, slots=True)
class Query:
    """Yielded by a body: send a bus query; resume with the reply (or fail on error)."""

    message: Any
    to: str | None
    timeout: float
    direct: bool = False


@dataclass(eq=False)
class Continuation:
    """A postponed command's resume handle: call :meth:`complete` or :meth:`fail` once."""

    executive: Executive
    node: Node
    finished: bool = False
    resume_body: Any = None  # TDL's RESUME clause: ctx.postpone(resume=fn)

    def resume(self, *args: Any, **kwargs: Any) -> bool:
        """Run the command's resume body (TDL's RESUME) with these arguments, in the
        command's context: what it returns completes the command, a task exception it
        raises fails it, and if it postpones again the command stays postponed (its new
        continuation is the one to resume next). Returns False if the command has ended
        meanwhile (terminated, failed): nothing was run.

        Raises:
            TdlError: there is no resume body, or this continuation was used already.
        """
        if self.resume_body is None:
            raise TdlError(f"{self.node!r} postponed without a resume body: complete() it")
        self._once()
        node = self.node
        if node.done or node.failed or node.state[L.TERMINATION] != L.ALIVE:
            return False
        ctx = TaskContext(self.executive, node)
        try:
            result = self.resume_body(ctx, *args, **kwargs)
        except TaskException as exc:
            self.executive.fail_task(self, exc)
            return True
        except Exception as exc:
            self.executive.fail_task(self, self.executive.as_task_error(node, exc))
            return True
        if ctx.continuation is None:
            self.executive.complete(self, result)
        return True

    def complete(self, result: Any = None) -> None:
        """Complete the command with ``result`` (TDL's resume)."""
        self._once()
        self.executive.complete(self, result)

    def fail(self, exc: TaskException) -> None:
        """Fail the command with a task exception."""
        self._once()
        self.executive.fail_task(self, exc)

    def _once(self) -> None:
        if self.finished:
            raise TdlError(f"the continuation of {self.node!r} was already used")
        self.finished = True


@dataclass
class Block:
    """A ``with`` block as a unit (TDL's nested ``WITH``): its tasks, and for a serial
    block the unit the next spawn waits for."""

    label: str | None
    serial: bool
    before: list[Node]  # what the block as a whole waits for (the outer serial's unit)
    members: list[Node]  # its tasks, nested blocks' included
    last: list[Node]  # serial: the unit the next spawn waits for (empty: ``before``)
    outer: Block | None

    def waits_on(self) -> list[Node]:
        """What a spawn in this block waits for."""
        return (self.last or self.before) if self.serial else self.before


class TaskContext:
    """The running task's view of the executive."""

    __slots__ = ("_blocks", "_unit", "continuation", "executive", "node", "waits")

    def __init__(self, executive: Executive, node: Node) -> None:
        self.executive = executive
        self.node = node
        self._blocks: dict[str, Any] = _NO_CONSTRAINTS  # replaced, never changed in place
        self._unit: Block | None = None  # the innermost ctx.block() being spawned in
        self.waits: list[Node] | None = None
        self.continuation: Continuation | None = None

    @property
    def resources(self) -> dict[str, Any]:
        """What the tasks of this agent share, by name (:attr:`Executive.resources`)."""
        return self.executive.resources

    # ------------------------------------------------------------ spawning

    def spawn(self, call: TaskCall, **constraints: Any) -> Node:
        """Spawn a child task with constraints (see :mod:`tdl.constraints`); returns its node.

        Raises:
            ConstraintError: a constraint is malformed or names an unknown task.
        """
        kw = normalize(constraints) if constraints else {}
        if self._blocks:
            kw = merge(self._blocks, kw)
        unit = self._unit
        before = unit.waits_on() if unit is not None else None
        if before:
            kw = merge({"serial": list(before)}, kw)
        if kw.get("wait"):
            if not self.node.task.is_generator:
                raise ConstraintError(
                    f"wait=True in {self.node.short_name}: only a generator body can wait; "
                    f"write 'yield task(...)' (or yield the node) in a generator body"
                )
            node = self.executive.spawn_child(self.node, call, kw, self)
            if self.waits is None:
                self.waits = []
            self.waits.append(node)
            self._joined(node)
            return node
        node = self.executive.spawn_child(self.node, call, kw, self)
        if unit is not None:
            self._joined(node)
        return node

    @contextmanager
    def block(self, label: str | None = None, *, serial: bool = False) -> Iterator[Block]:
        """A ``with`` block as a unit (TDL's ``WITH (SERIAL|PARALLEL) { ... }`` with a
        label): ``serial=True``, each task in it waits for the one before (a nested
        block counts as one: the next task waits for all of it); the default, parallel,
        cancels an enclosing serial block for its own tasks, the block as a whole still
        waiting for the outer block's previous unit. ``label`` names the block: a
        constraint on it (``serial="setup"``, ``achieved("setup")``) is on all its tasks.
        """
        outer = self._unit
        unit = Block(label, serial, outer.waits_on() if outer else [], [], [], outer)
        self._unit = unit
        try:
            yield unit
        finally:
            self._unit = outer
            if outer is not None:
                outer.members += unit.members
                if outer.serial and unit.members:
                    outer.last = list(unit.members)  # the next unit waits for all of it
            if label:
                self.executive.name_group(self.node, label, unit.members)

    def _joined(self, node: Node) -> None:
        unit = self._unit
        if unit is None:
            return
        unit.members.append(node)
        if unit.serial:
            unit.last = [node]

    @contextmanager
    def constraints(self, **constraints: Any) -> Iterator[None]:
        """Apply constraints to every spawn in the block (TDL's ``WITH (...) { ... }``)."""
        outer = self._blocks
        self._blocks = merge(outer, normalize(constraints))
        try:
            yield
        finally:
            self._blocks = outer

    def constrain(self, ref: Any, **constraints: Any) -> None:
        """Constrain a task already spawned (TDL's stand-alone ``ref constraint;``)."""
        node = self.executive.resolve(
            self.node, ref, self.node.last_child, self, "constrain", scope=self.node
        )
        if node is None:
            raise ConstraintError(f"constrain: no task {ref!r}")
        self.executive.constrain(node, **constraints)

    def add_handler(self, handler: TaskCall) -> None:
        """Attach an exception handler to this task (tried before those attached earlier)."""
        kw = normalize({"handlers": handler})
        if self.node.handlers is None:
            self.node.handlers = []
        self.node.handlers.insert(0, kw["handlers"][0])

    # ------------------------------------------------------------- waiting

    def sleep(self, seconds: float) -> Sleep:
        """Yield this to wait ``seconds`` on the executive's clock."""
        if seconds < 0:
            raise ValueError(f"sleep: seconds must be >= 0, got {seconds}")
        return Sleep(seconds)

    def query(
        self, message: Any, *, to: str | None = None, timeout: float = 5.0, direct: bool = False
    ) -> Query:
        """Yield this to send a bus query and resume with the reply (``direct``: on a direct
        connection where the module asked offers one, :meth:`ipc.Module.query_notify`; not
        on a simulated clock, where the command fails with the bus's error)."""
        return Query(message, to, timeout, direct)

    def postpone(self, resume: Any = None) -> Continuation:
        """Return without completing (TDL's POSTPONE): the command completes when the
        continuation says so. ``resume``: the command's resume body (TDL's RESUME clause),
        ``resume(ctx, *args)``, run by :meth:`Continuation.resume`."""
        if self.continuation is None:
            self.continuation = Continuation(self.executive, self.node, resume_body=resume)
        elif resume is not None:
            self.continuation.resume_body = resume
        return self.continuation

    # ------------------------------------------------------ ending, control

    def fail(self, exc: TaskException) -> None:
        """Fail this task with a task exception (TDL's FAIL); same as ``raise exc``."""
        if not isinstance(exc, TaskException):
            raise TypeError(f"fail takes a TaskException, got {exc!r}")
        raise exc

    def terminate(self, ref: Any = THIS) -> None:
        """Terminate a task (default: this one) and its subtree (TDL's TERMINATE); a group
        (a block's label, ``"f2[.]"``, a list) terminates each of its tasks."""
        if ref is THIS:
            nodes = [self.node]
        else:
            nodes = self.executive.resolve_all(
                self.node, ref, self.node.last_child, self, "terminate", scope=self.node
            )
        for node in nodes:
            self.executive.schedule(self.executive.terminate_node, node)

    def activate(self, ref: Any) -> None:
        """Activate a monitor now (TDL's ACTIVATE): one run of its body, as a child node.
        A monitor with no period runs only when activated."""
        node = self.executive.resolve(
            self.node, ref, self.node.last_child, self, "activate", scope=self.node
        )
        if node is not None:
            self.executive.activate(node)

    def trigger(self) -> None:
        """In a monitor activation: the watched condition happened (TDL's TRIGGER)."""
        self.executive.trigger_activation(self.node)

    # ------------------------------------------------------------ handlers

    @property
    def exception(self) -> TaskException | None:
        """In an exception handler: the exception being handled."""
        f = self.node.failure
        return f.exception if f is not None else None

    @property
    def failed(self) -> Node | None:
        """In an exception handler: the node that failed."""
        f = self.node.failure
        return f.node if f is not None else None

    def bypass(self) -> None:
        """In an exception handler: pass the exception on to the next handler up (TDL's FAIL;)."""
        from tdl.failures import _Bypass

        raise _Bypass()

    def retry(self) -> Node:
        """In an exception handler: spawn the failed task again in its place.

        The new node takes over what waited on the failed one, its label and
        its handlers (whose activation counts carry over).
        """
        return self.executive.retry_failed(self.node)

    # ------------------------------------------------------------- reading

    @property
    def args(self) -> tuple[Any, ...]:
        return self.node.call.args

    @property
    def agent(self) -> str:
        """The name of the agent running this task."""
        return self.executive.agent

    @property
    def activation(self) -> int:
        """In a monitor activation: which one (1, 2, ...)."""
        parent = self.node.parent
        return parent.activations if parent is not None else 0

    def _monitor(self) -> Node | None:
        parent = self.node.parent
        return parent if parent is not None and parent.kind is Kind.MONITOR else None

    @property
    def activations(self) -> int:
        """In a monitor activation: how many activations its monitor has had so far."""
        m = self._monitor()
        return m.activations if m is not None else 0

    @property
    def triggers(self) -> int:
        """In a monitor activation: how many times its monitor has triggered so far."""
        m = self._monitor()
        return m.triggers if m is not None else 0

    @property
    def monitor_options(self) -> dict[str, Any]:
        """In a monitor activation: its monitor's ``period``, ``max_activations`` and
        ``max_triggers`` (None: not set), as defined and as overridden at its spawn."""
        m = self._monitor()
        opts = m.result if m is not None and isinstance(m.result, dict) else {}
        return {k: opts.get(k) for k in ("period", "max_activations", "max_triggers")}

    @property
    def persistent(self) -> dict[str, Any]:
        """Variables that persist (TDL's persistent variables): in a monitor activation, one
        dict shared by all the monitor's activations; elsewhere, this task's own."""
        owner = self._monitor() or self.node
        if owner.persistent is None:
            owner.persistent = {}
        return owner.persistent

    def now(self) -> float:
        """The executive's clock (wall or simulated seconds)."""
        return self.executive.clock.now()
