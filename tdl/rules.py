"""How each kind of node lives: one rules object per kind (goal, command, monitor, handler).

The kernel (:mod:`tdl.executive`) asks a node's rules where its body runs and what
its intervals wait for, instead of checking its kind; a new kind is one entry here.
TDL leaves open where a body runs; our choices (docs/tdl.md, "The life cycle"):

- a goal (and an exception handler) runs its body at the start of expansion, and its
  expansion completes when the body is done and its children are expanded;
- a command's handling and expansion are instant, its body runs at the start of
  execution;
- a monitor's execution runs activations (child commands), by period or when activated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from tdl.tasks import Kind

# What starting execution can do; the kernel has one handler for each (a table).
EXECUTIONS = ("children", "body", "activations")


@dataclass(frozen=True, slots=True)
class Rules:
    kind: Kind
    # The body runs at the start of expansion, which waits for the children's (goals,
    # handlers); otherwise expansion is instant.
    expands: bool
    # Execution starts only once the parent's has (all but handlers: a handler's node may
    # have failed, and the handler must run regardless).
    waits_for_parent: bool
    # What starting execution does: "children" (release the children's execution),
    # "body" (run the body: commands), "activations" (a monitor's).
    execution: str
    # Its execution is its body (a command): the kernel's fast path for leaves.
    body: bool = field(init=False)

    def __post_init__(self) -> None:
        if self.execution not in EXECUTIONS:
            raise ValueError(f"execution {self.execution!r} (known: {', '.join(EXECUTIONS)})")
        object.__setattr__(self, "body", self.execution == "body")

    @property
    def polls(self) -> bool:
        """A monitor: its execution is a series of activations."""
        return self.execution == "activations"


RULES: dict[Kind, Rules] = {
    Kind.GOAL: Rules(Kind.GOAL, expands=True, waits_for_parent=True, execution="children"),
    Kind.HANDLER: Rules(Kind.HANDLER, expands=True, waits_for_parent=False, execution="children"),
    Kind.COMMAND: Rules(Kind.COMMAND, expands=False, waits_for_parent=True, execution="body"),
    Kind.MONITOR: Rules(
        Kind.MONITOR, expands=False, waits_for_parent=True, execution="activations"
    ),
}
