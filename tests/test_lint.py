"""The code stays lint-clean and formatted (ruff, configured in pyproject.toml)."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT


def _ruff(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args], cwd=ROOT, capture_output=True, text=True
    )


def test_ruff_check_is_clean() -> None:
    r = _ruff("check", ".")
    assert r.returncode == 0, r.stdout + r.stderr


def test_ruff_format_is_clean() -> None:
    r = _ruff("format", "--check", ".")
    assert r.returncode == 0, r.stdout + r.stderr


# A module's name says which layer's concept it is: no two share one, except each
# package's own messages and errors (the convention), and these, each the concept of its
# own package where it is read with its package's name (simulator.model, the robot kinds;
# syndicate.planner.model, the planning problem; likewise process and world).
SHARED_NAMES = {"__init__", "__main__", "messages", "errors", "model", "process", "world"}


def test_no_two_modules_of_the_layers_share_a_name() -> None:
    seen: dict[str, list[str]] = {}
    for pkg in ("ipc", "tdl", "behaviors", "simulator", "syndicate"):
        for path in (ROOT / pkg).rglob("*.py"):
            seen.setdefault(path.stem, []).append(str(path.relative_to(ROOT)))
    shared = {n: p for n, p in seen.items() if len(p) > 1 and n not in SHARED_NAMES}
    assert not shared, shared
