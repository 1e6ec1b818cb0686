"""The executive's kernel owns node state (issue #15): no module outside the kernel
(tdl/executive.py, tdl/kernel.py and its parts) writes a node's state, blocks or
counters, or reads the executive's private members.

Checked on the source (``ast``), for every module of the project, so that a new module
that reaches in fails here.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

KERNEL = {
    ROOT / "tdl" / f"{name}.py"
    for name in ("executive", "kernel", "binding", "bodies", "failures", "termination", "monitors")
}
PACKAGES = ("tdl", "syndicate", "behaviors", "simulator", "ipc", "examples", "benchmarks")
# A node's fields that only the kernel changes.
NODE_STATE = {"state", "blocks", "exp_pending", "exec_pending", "term_pending", "in_exp", "done"}


def private_members() -> set[str]:
    """The kernel's private names: its classes' methods and the attributes they set on self."""
    names: set[str] = set()
    for path in KERNEL:
        for cls in ast.parse(path.read_text()).body:
            if isinstance(cls, ast.ClassDef):
                names |= private_of(cls)
    return names


def private_of(cls: ast.ClassDef) -> set[str]:
    names = {
        f.name
        for f in cls.body
        if isinstance(f, ast.FunctionDef) and f.name.startswith("_") and not f.name.startswith("__")
    }
    for node in ast.walk(cls):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id == "self"
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            names.add(node.attr)
    return names


def offences(path: Path, private: set[str], node_fields: bool = True) -> list[str]:
    """What in ``path`` reaches into the kernel (``node_fields``: also a Node's fields
    written, checked where Node is in reach: the tdl package)."""
    out = []
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and node.attr in private
            and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
        ):
            out.append(f"{path.relative_to(ROOT)}:{node.lineno}: reads the executive's {node.attr}")
        targets: list[ast.expr] = []
        if not node_fields:
            continue
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        for t in targets:
            base = t.value if isinstance(t, ast.Subscript) else t
            if isinstance(base, ast.Attribute) and base.attr in NODE_STATE:
                owner = base.value
                if not (isinstance(owner, ast.Name) and owner.id == "self"):
                    out.append(f"{path.relative_to(ROOT)}:{t.lineno}: writes a node's {base.attr}")
    return out


def test_no_module_outside_the_kernel_writes_node_state_or_reads_its_privates() -> None:
    private = private_members()
    assert {"_spawn", "_agenda", "_unblock", "_resolve"} <= private  # the check sees them
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if path not in KERNEL:
                found += offences(path, private, node_fields=package == "tdl")
    assert found == []


def test_the_check_finds_what_it_is_for(tmp_path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        "def f(ex, node):\n"
        "    ex._agenda.append(1)\n"
        "    node.state[2] = 3\n"
        "    node.blocks[0] += 1\n"
        "    node.parent.exp_pending -= 1\n"
    )
    bad = bad.rename(ROOT / "tests" / "tdl" / "_scratch_offender.py")
    try:
        got = offences(bad, private_members())
    finally:
        bad.unlink()
    assert len(got) == 4, got
