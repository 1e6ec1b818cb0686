"""A node of the task tree: one spawned task, its four intervals and its children.

Nodes are made by the executive; users get them back from ``ctx.spawn`` and
read them (``state``, ``achieved``, ``children``...), or pass them as refs in
constraints. Finished nodes stay in the tree for inspection unless the
executive was made with ``persist=False``.
"""

from __future__ import annotations

import array
from typing import TYPE_CHECKING, Any

from tdl import lifecycle as L
from tdl.rules import RULES, Rules

if TYPE_CHECKING:
    from tdl.errors import TaskException
    from tdl.tasks import Kind, TaskCall, TaskDef


_NO_BLOCKS = array.array("i", (0, 0, 0))
assert L.PENDING == 0 and L.ALIVE == 0


class Node:
    """One task in the tree."""

    __slots__ = (
        "activations",
        "awaited",
        "blocks",
        "body",
        "call",
        "children",
        "constraints",
        "done",
        "exception",
        "exec_pending",
        "exp_pending",
        "failed",
        "failure",
        "groups",
        "handler_uses",
        "handlers",
        "id",
        "in_exp",
        "kind",
        "label",
        "labels",
        "last_child",
        "parent",
        "persistent",
        "remote",
        "result",
        "rules",
        "served",
        "settled",
        "state",
        "suspended",
        "task",
        "term_pending",
        "timers",
        "times",
        "triggers",
        "waiters",
        "warned",
    )

    def __init__(
        self, node_id: int, call: TaskCall, parent: Node | None, label: str | None
    ) -> None:
        self.id = node_id
        self.call = call
        self.task: TaskDef = call.task
        self.kind: Kind = call.task.kind
        rules = self.task.rules  # how this kind lives (tdl.rules): once per task, not per node
        if rules is None:  # (an Enum's hash is Python code: too slow for every spawn)
            rules = self.task.rules = RULES[self.kind]
        self.rules: Rules = rules
        self.parent = parent
        self.label = label
        # Few containers per node, and untracked ones where possible: a tree of
        # ten thousand nodes is otherwise rescanned by the cyclic GC again and again.
        self.children: list[Node] | tuple[()] = ()  # a list from the first child on
        self.labels: dict[str, Node] | None = None
        self.last_child: Node | None = None
        self.state = bytearray(4)  # per interval; all start at 0 (pending / alive)
        self.blocks = _NO_BLOCKS.__copy__()
        self.exp_pending = 1  # the body (goals), or nothing to expand (others: set at start)
        self.exec_pending = 1  # own expansion (goals) / own body (commands)
        self.term_pending = 0
        self.waiters: list[Any] | None = None  # see Executive._add_waiter
        self.awaited = 0  # bit (interval * 3 + point) set: something waits on that event
        self.handlers: list[Any] | None = None
        self.handler_uses: dict[int, int] | None = None
        self.constraints: dict[str, Any] | None = None
        self.body: Any = None
        self.result: Any = None
        self.exception: TaskException | None = None
        self.failed = False
        self.failure: Any = None  # exception handlers: the failure being handled
        self.in_exp = False  # counted in the parent's pending expansion
        self.settled = False
        self.done = False
        self.suspended = 0
        self.remote: Any = None  # a stand-in for a task running on another agent
        self.served: Any = None  # a root run here for another agent
        self.timers: list[Any] | None = None
        self.times: list[float] | None = None
        self.activations = 0
        self.triggers = 0
        self.warned: list[str] | None = None  # constraints taken as no-ops (see warnings)
        self.persistent: dict[str, Any] | None = None  # ctx.persistent (monitors: shared)
        self.groups: dict[str, list[Node]] | None = None  # labelled ctx.block()s spawned here

    @property
    def warnings(self) -> list[str]:
        """What was wrong with this task's constraints but, as in TDL, not an error: a
        label naming no task (the constraint is a no-op, its event counted as happened)."""
        return list(self.warned or ())

    # ------------------------------------------------------------ reading

    @property
    def name(self) -> str:
        """The task's name."""
        return self.task.name

    @property
    def short_name(self) -> str:
        """The task's name without its module."""
        return self.task.name.rsplit(".", 1)[-1]

    def interval_state(self, interval: str) -> str:
        """TDL's name of one interval's state, e.g. ``node.interval_state("execution")``."""
        i = L.parse_interval(interval)
        return L.state_name(i, self.state[i])

    @property
    def status(self) -> str:
        """One word: pending, handling, expanding, achieving, achieved, failed, terminated..."""
        if self.failed:
            return "failed"
        if self.state[L.TERMINATION] == L.TERMINATED:
            return "terminated"
        if self.state[L.TERMINATION] == L.TERMINATING:
            return "terminating"
        if self.state[L.EXECUTION] == L.DONE:
            return "achieved"
        for i in (L.EXECUTION, L.EXPANSION, L.HANDLING):
            if self.state[i] == L.RUNNING:
                return ("handling", "expanding", "achieving")[i]
        if self.suspended:
            return "suspended"
        if self.state[L.HANDLING] == L.DONE:
            return "handled"
        return "pending"

    @property
    def achieved(self) -> bool:
        return self.state[L.EXECUTION] == L.DONE

    @property
    def terminated(self) -> bool:
        return self.state[L.TERMINATION] == L.TERMINATED

    @property
    def root(self) -> Node:
        """The root of this node's tree."""
        n = self
        while n.parent is not None:
            n = n.parent
        return n

    def path(self) -> list[str]:
        """Names from the root to this node."""
        chain: list[str] = []
        n: Node | None = self
        while n is not None:
            chain.append(n.short_name + (f"[{n.label}]" if n.label else ""))
            n = n.parent
        return chain[::-1]

    def walk(self):
        """This node and its descendants, depth first."""
        stack = [self]
        while stack:
            n = stack.pop()
            yield n
            stack.extend(reversed(n.children))

    def __repr__(self) -> str:
        label = f" {self.label!r}" if self.label else ""
        return f"<{self.kind.value} {self.short_name}#{self.id}{label} {self.status}>"
