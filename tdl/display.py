"""Looking at a task tree: indented text with each node's state, and Graphviz DOT."""

from __future__ import annotations

from collections.abc import Iterable

from tdl import lifecycle as L
from tdl.node import Node

_COLOURS = {
    "achieved": "palegreen",
    "failed": "salmon",
    "terminated": "lightgrey",
    "achieving": "lightskyblue",
    "expanding": "lightyellow",
    "suspended": "plum",
}


def describe(node: Node) -> str:
    """One line: kind, name, label, status and the four interval states."""
    label = f" [{node.label}]" if node.label else ""
    states = " ".join(L.state_name(i, node.state[i]) for i in range(4))
    extra = f" {node.exception!r}" if node.exception is not None else ""
    where = f" on {node.remote.agent}" if node.remote is not None else ""
    return (
        f"{node.kind.value} {node.short_name}#{node.id}{label}{where}: {node.status} "
        f"({states}){extra}"
    )


def dump(roots: Iterable[Node]) -> str:
    """The trees as indented text, one node a line."""
    lines: list[str] = []

    def visit(n: Node, depth: int) -> None:
        lines.append("  " * depth + describe(n))
        for c in n.children:
            visit(c, depth + 1)

    for r in roots:
        visit(r, 0)
    return "\n".join(lines)


def to_dot(roots: Iterable[Node]) -> str:
    """The trees in Graphviz DOT, nodes coloured by status."""
    out = ["digraph tasks {", '  node [shape=box, style=filled, fontname="Helvetica"];']
    for r in roots:
        for n in r.walk():
            text = (
                f"{n.short_name}#{n.id}" + (f"\\n[{n.label}]" if n.label else "") + f"\\n{n.status}"
            )
            colour = _COLOURS.get(n.status, "white")
            out.append(f'  n{n.id} [label="{text}", fillcolor={colour}];')
            if n.parent is not None:
                out.append(f"  n{n.parent.id} -> n{n.id};")
    out.append("}")
    return "\n".join(out)
