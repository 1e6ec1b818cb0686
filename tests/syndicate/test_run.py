"""``syndicate run TREE.py``: a user's own task tree against a world, and its errors."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
import time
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


@pytest.fixture(scope="module")
def own_world_run(tmp_path_factory) -> tuple[int, str, Path, Path]:
    """The tree on a world of the test's own, as separate processes, recorded (shared by
    the run's tests and the recording's, tests/syndicate/test_foxglove.py)."""
    tmp_path = tmp_path_factory.mktemp("own")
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
    report, record = tmp_path / "report.json", tmp_path / "run.mcap"
    code, out, _ = run(
        str(TREE), "--world", str(world), "--report", str(report), "--record", str(record)
    )
    return code, out, report, record


@pytest.mark.timeout(300)
def test_a_users_tree_runs_on_a_world_of_its_own_across_processes(own_world_run) -> None:
    code, out, report, _ = own_world_run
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


# ------------------------------------------------------------ the recording, in Foxglove


def complete(schema: dict, value: object, where: str) -> None:
    """Every field Foxglove's schema names is there (its schemas mark none required, and a
    player fills no defaults for JSON), down through objects and arrays."""
    if "oneOf" in schema or "type" not in schema:
        return
    if schema["type"] == "object" and "properties" in schema:
        assert isinstance(value, dict), where
        for key, sub in schema["properties"].items():
            assert key in value, f"{where}: no {key!r}"
            complete(sub, value[key], f"{where}.{key}")
    elif schema["type"] == "array" and "items" in schema:
        for i, item in enumerate(value):  # type: ignore[arg-type]
            complete(schema["items"], item, f"{where}[{i}]")


@pytest.fixture(scope="module")
def foxglove(own_world_run) -> dict[str, list]:
    """The recording's Foxglove channels: topic -> [(log time s, schema, data)]."""
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with own_world_run[3].open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            out.setdefault(channel.topic, []).append(
                (message.log_time / 1e9, schema, json.loads(message.data))
            )
    return out


def test_the_recording_carries_foxglove_messages_valid_against_their_schemas(foxglove) -> None:
    import jsonschema

    from syndicate.view.foxglove import schema as shipped

    names = {t: rows[0][1].name for t, rows in foxglove.items() if t.startswith("/")}
    assert names["/scene"] == "foxglove.SceneUpdate" and names["/log"] == "foxglove.Log"
    assert names["/tf"] == "foxglove.FrameTransforms"
    assert names["/plan/rib-carrier-1"] == names["/plan/rib-catcher-1"] == "foxglove.PosesInFrame"
    checked = 0
    for topic, name in names.items():
        expected = shipped(name.removeprefix("foxglove."))
        validator = jsonschema.Draft202012Validator(expected)
        for _, schema, data in foxglove[topic]:
            assert json.loads(schema.data) == expected  # Foxglove's own schema, as published
            validator.validate(data)
            complete(expected, data, topic)
            checked += 1
    assert checked > 100


def stamp_s(stamp: dict) -> float:
    return stamp["sec"] + stamp["nsec"] / 1e9


def quaternion_angle(q: dict) -> float:
    assert q["x"] == q["y"] == 0.0  # a rotation about z: the floor is 2D
    return 2 * math.atan2(q["z"], q["w"])


def test_foxglove_times_are_simulated_and_robot_frames_follow_the_poses(
    foxglove, own_world_run
) -> None:
    report = json.loads(own_world_run[2].read_text())
    poses = foxglove["sim.Poses"]
    # The log time is the simulated time (lockstep): from 0 to the run's end.
    assert poses[0][0] == 0.0 and all(abs(t - d["time"]) < 1e-9 for t, _, d in poses)
    assert abs(poses[-1][0] - report["sim_seconds"]) < 0.1
    # Every frame is stamped with its log time; the last is where the simulator last had
    # each robot (to the 0.1 mm the coordinates are rounded to).
    tf = foxglove["/tf"]
    assert len(tf) > 10 * report["sim_seconds"] * 0.9  # 10 Hz of simulated time
    for t, _, d in tf:
        assert all(abs(stamp_s(x["timestamp"]) - t) < 1e-9 for x in d["transforms"])
    at = max(i for i, (t, _, _) in enumerate(poses) if t <= tf[-1][0])
    last = {r["name"]: r for r in poses[at][2]["robots"]}
    frames = {x["child_frame_id"]: x for x in tf[-1][2]["transforms"]}
    assert set(frames) == {f"robot/{n}" for n in last}
    for name, r in last.items():
        x = frames[f"robot/{name}"]
        assert x["parent_frame_id"] == "floor" and x["translation"]["z"] == 0.0
        assert abs(x["translation"]["x"] - r["x"]) < 1e-4
        assert abs(x["translation"]["y"] - r["y"]) < 1e-4
        assert abs(math.remainder(quaternion_angle(x["rotation"]) - r["theta"], math.tau)) < 1e-6


def test_the_foxglove_scene_holds_the_worlds_regions_parts_and_robots(foxglove) -> None:
    from syndicate.world import load_factory

    # The whole scene, once the leader has said what the floor is (at the start), again.
    wholes = [
        (t, d) for t, _, d in foxglove["/scene"] if any("region/" in e["id"] for e in d["entities"])
    ]
    assert wholes[0][0] == 0.0 and len(wholes) >= 10
    whole = {e["id"]: e for e in wholes[-1][1]["entities"]}
    regions = {f"region/{n}" for n in load_factory().regions}  # the roster's world: its floor
    assert {i for i in whole if i.startswith("region/")} == regions
    assert {i for i in whole if i.startswith("robot/")} == {
        "robot/rib-carrier-1",
        "robot/rib-catcher-1",
    }
    assert {i for i in whole if i.startswith("part/")}  # the depot's parts
    robot = whole["robot/rib-carrier-1"]
    assert robot["frame_id"] == "robot/rib-carrier-1" and robot["frame_locked"]
    assert robot["triangles"] and robot["texts"][0]["text"] == "rib-carrier-1"
    region = whole["region/Corridor3"]
    assert region["frame_id"] == "floor" and not region["frame_locked"]
    assert region["lines"][0]["type"] == 1 and region["texts"][0]["text"] == "Corridor3"


def test_a_foxglove_plan_is_where_the_robot_went(foxglove) -> None:
    poses = foxglove["sim.Poses"]
    for robot in ("rib-carrier-1", "rib-catcher-1"):
        rows = foxglove[f"/plan/{robot}"]
        done = 0
        for (_, _, plan), (t_end, _, after) in itertools.pairwise(rows):
            if not plan["poses"] or after["poses"]:
                continue  # a plan is followed by the empty one its answer sends
            goal = plan["poses"][-1]
            end = next(d for t, _, d in poses if t >= t_end)
            r = next(r for r in end["robots"] if r["name"] == robot)
            assert (
                math.dist((r["x"], r["y"]), (goal["position"]["x"], goal["position"]["y"])) < 0.01
            )
            done += 1
        assert done >= 4  # out and back: each a few moves


def test_the_recordings_log_has_the_run_in_order(foxglove) -> None:
    logs = [(t, d) for t, _, d in foxglove["/log"]]
    assert [abs(stamp_s(d["timestamp"]) - t) < 1e-9 for t, d in logs] == [True] * len(logs)
    # The report last, of what the run said (a query answered with an error as the
    # processes stop, at debug level, may be recorded after it on a loaded machine).
    last = max(k for k, (_, d) in enumerate(logs) if d["level"] >= 2)
    assert logs[last][1]["message"] == "report: ok" and logs[last][1]["level"] == 2
    assert all(d["level"] == 1 for _, d in logs[last + 1 :])
    # The bus's start-up errors (a readiness poll answered before its peer is up) once each.
    errors = [d["message"] for _, d in logs if d["level"] == 1]
    assert len(errors) == len(set(errors))


@pytest.mark.timeout(120)
def test_a_start_that_works_past_its_allowance_is_waited_for_and_one_that_idles_is_not(
    tmp_path, monkeypatch
) -> None:
    # The launcher's readiness wait goes on while the processes starting use CPU (a large
    # world laid out on a busy machine) and ends once they stop using it. Scaled down
    # here: 1.5 s allowed, 2 s without CPU ends it; the leader imports the user's tree,
    # which first spends 5 s computing, or 30 s asleep.
    from syndicate import launcher
    from syndicate.world import load_world

    monkeypatch.setattr(launcher, "READY_BASE_S", 1.0)
    monkeypatch.setattr(launcher, "STALL_S", 2.0)
    scenario = load_world().scenario()
    for name, first in (
        ("busy", "while time.process_time() < 5.0: pass"),
        ("idle", "time.sleep(30)"),
    ):
        tree = tmp_path / f"{name}.py"
        tree.write_text(TREE.read_text() + f"\nimport time\n\n{first}\n")
        stack = launcher.Stack(scenario, placement="one", executives=True, tree=str(tree))
        t0 = time.monotonic()
        if name == "busy":
            with stack:
                assert time.monotonic() - t0 > 4.5  # waited for, past its allowance
        else:
            with pytest.raises(TimeoutError, match=r"of 2 s allowed for 1 processes, \d+ s idle"):
                with stack:
                    pass
            assert time.monotonic() - t0 < 20  # not waited for to the end of its sleep
