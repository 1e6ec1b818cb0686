"""``syndicate run TREE.py``: a user's own task tree against a world, and its errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

TREE = ROOT / "examples" / "t03_own_tree.py"


def run(*args: str) -> tuple[int, str, str]:
    p = subprocess.run(
        [sys.executable, "-m", "syndicate.cli", "run", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    print(p.stdout[-3000:], p.stderr[-3000:])
    return p.returncode, p.stdout, p.stderr


def check_report(report: Path) -> dict:
    data = json.loads(report.read_text())
    assert data["ok"] and data["unintended_collisions"] == 0 and data["collisions"] == []
    # Their routes met: one waited for the other (for an intersection or the floor).
    waits = sum(v["waits"] for v in data["intersections"].values())
    assert waits + data["floor_waits"] >= 1
    # Both came home.
    table = {r["name"]: r for r in data["robots"]}
    assert table["rib-carrier-1"]["workspace"] == table["rib-catcher-1"]["workspace"] == "Parking1"
    assert data["ribs_installed"] == 0 and 10 < data["sim_seconds"] < 200
    return data


@pytest.mark.timeout(300)
def test_a_users_tree_runs_on_the_default_world(tmp_path) -> None:
    report = tmp_path / "report.json"
    code, out, _ = run(str(TREE), "--placement", "one", "--report", str(report))
    assert code == 0 and "starting 1 processes (one, lockstep)" in out
    data = check_report(report)
    # From spaces 7 and 8 they both crossed Intersection1, one after the other.
    assert data["intersections"]["Intersection1"] == {"passages": 2, "waits": 1}


@pytest.mark.timeout(300)
def test_a_users_tree_runs_on_a_world_of_its_own_across_processes(tmp_path) -> None:
    world = tmp_path / "world"
    world.mkdir()
    (world / "roster.json").write_text(
        json.dumps(
            {
                "robots": [
                    {"kind": "rib-carrier", "count": 1},
                    {"kind": "rib-catcher", "count": 1},
                ],
                "parking_lot": "Parking1",
            }
        )
    )
    report = tmp_path / "report.json"
    code, out, _ = run(str(TREE), "--world", str(world), "--report", str(report))
    assert code == 0 and "starting 8 processes (separate, lockstep)" in out
    data = check_report(report)
    assert [r["name"] for r in data["robots"]] == ["rib-carrier-1", "rib-catcher-1"]
    # In spaces 1 and 2 now, west of the intersection: they met on the corridor's floor.
    assert data["floor_waits"] >= 1 and data["intersections"]["Intersection1"]["passages"] == 0


def test_a_tree_without_its_root_or_file_is_refused_before_anything_starts(tmp_path) -> None:
    bad = tmp_path / "tree.py"
    bad.write_text("from tdl import goal\n\n@goal\ndef other(ctx):\n    pass\n")
    code, out, err = run(str(bad))
    assert code == 2 and "no task named 'main' (its tasks: other;" in err
    assert "starting" not in out
    code, _, err = run(str(tmp_path / "missing.py"))
    assert code == 2 and "not a Python file" in err
    broken = tmp_path / "broken.py"
    broken.write_text("import no_such_module\n")
    code, _, err = run(str(broken))
    assert code == 2 and "failed to import: ModuleNotFoundError" in err
    # --task names another root; this one has nothing to do, and the run is ok.
    report = tmp_path / "report.json"
    code, _, _ = run(str(bad), "--task", "other", "--placement", "one", "--report", str(report))
    assert code == 0 and json.loads(report.read_text())["ok"]
