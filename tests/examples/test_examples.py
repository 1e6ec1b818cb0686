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


def test_group_rotation_keeps_the_formation_rigid() -> None:
    out = run_example("t02_group_rotation.py", timeout=170)
    print(out)
    assert out.count("holds the") == 4
    line = next(x for x in out.splitlines() if x.startswith("formation:"))
    mm = float(line.split(":")[-1].split()[0])
    assert mm <= 1.0
    assert "collisions: 0" in out
    assert "heading +90.0 deg" in out
