"""A robot's processes import only what they use (issue #16: each at most 30 MB resident).

Checked on what each entry point imports (a fresh interpreter each), not on megabytes:
the figures are ``benchmarks/memory.py``'s.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT

HEAVY = ("numpy", "shapely", "pymunk", "matplotlib", "ortools", "networkx", "asyncio", "ssl")


def imported(module: str) -> set[str]:
    code = f"import sys, json, {module}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return set(json.loads(out.stdout))


@pytest.mark.parametrize(
    ("entry", "not_there"),
    [
        ("behaviors.layer", (*HEAVY, "tdl", "transitions", "ipc.broker", "simulator.world")),
        ("syndicate.agent", (*HEAVY, "ipc.broker", "simulator.world", "syndicate.state")),
    ],
)
def test_a_robots_processes_do_not_import_what_they_do_not_use(entry, not_there) -> None:
    got = imported(entry)
    assert entry in got and "ipc.module" in got
    assert sorted(m for m in not_there if m in got) == []


def test_the_packages_front_names_still_import_on_use() -> None:
    import behaviors
    import ipc
    import simulator

    assert simulator.World.__module__ == "simulator.world"
    assert behaviors.move_to.name == "behaviors.commands.move_to"
    assert ipc.Central.__module__ == "ipc.broker"
    with pytest.raises(AttributeError, match="no attribute 'Wrold'"):
        simulator.Wrold  # noqa: B018
