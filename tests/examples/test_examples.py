"""The examples run, and do what they say."""

from __future__ import annotations

import json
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


def test_a_world_and_tree_of_ones_own_run_from_one_library_call() -> None:
    """examples/t04: the workshop's stocktake, by ``syndicate.run`` in one process."""
    import math

    import syndicate
    from syndicate.world import load_world

    world = ROOT / "examples" / "worlds" / "workshop"
    report = syndicate.run(ROOT / "examples" / "t04_own_world.py", world, placement="one", seed=3)
    assert report["ok"] and report["unintended_collisions"] == 0 and report["collisions"] == []
    # Each part's offset from its slot, as the robots sensed it, is where the seed put it.
    parts = {p["name"]: p["pose"] for p in load_world(directory=world).scenario(seed=3)["parts"]}
    slots = load_world(directory=world).factory.slots
    expected = {
        name: round(1000 * math.hypot(parts[name]["x_m"] - s.x, parts[name]["y_m"] - s.y), 3)
        for name, s in slots.items()
        if name in ("front-spar", "rear-spar", "rib-1", "rib-3")
    }
    assert report["result"] == expected and 0 < max(expected.values()) <= 3 * math.sqrt(2)
    # Both went home to the workshop's own parking bay.
    assert {r["name"]: r["workspace"] for r in report["robots"]} == {
        "rib-carrier-1": "Bay",
        "rib-carrier-2": "Bay",
    }


def test_the_library_call_says_why_a_world_is_refused(tmp_path) -> None:
    import pytest

    import syndicate

    roster = {"robots": [{"kind": "rib-carier", "count": 1}], "parking_lot": "Parking1"}
    (tmp_path / "roster.json").write_text(json.dumps(roster))
    with pytest.raises(syndicate.RunFailed, match="rib-carier") as caught:
        syndicate.run(ROOT / "examples" / "t04_own_world.py", tmp_path, placement="one")
    assert caught.value.code == 2


def test_import_syndicate_gives_the_names_a_user_starts_with() -> None:
    import syndicate
    from syndicate.launcher import Stack
    from syndicate.world import load_world

    assert syndicate.Stack is Stack and syndicate.load_world is load_world
    assert callable(syndicate.run) and callable(syndicate.load_site)
    assert {"Stack", "run", "load_world", "load_site", "check_world"} <= set(dir(syndicate))
