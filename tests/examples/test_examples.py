"""The examples run, and do what they say."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT


def run_example(name: str, timeout: float = 120) -> str:
    r = subprocess.run(
        [sys.executable, str(ROOT / "examples" / name)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_polygon_detours_around_the_obstacle_and_closes_the_square() -> None:
    out = run_example("t01_polygon.py")
    print(out)
    assert "taking a detour" in out
    assert out.count("done at") == 4
    assert "closed the square" in out
    assert "handler detour" in out and "achieved" in out.splitlines()[-3]
