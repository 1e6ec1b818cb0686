"""Seeing a run: MCAP recordings, render, replay and the headless viewer, across processes."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from PIL import Image

import ipc
from behaviors.commands import grab, move_to, translate
from simulator.geometry import Pose
from simulator.messages import Poses
from syndicate.launcher import Stack
from syndicate.view.render import render
from syndicate.view.replay import play
from syndicate.view.scene import Scene
from tdl import goal
from tests.behaviors.rig import robot, spar
from tests.conftest import ROOT

SCENARIO = {
    "robots": [
        robot("c1", "spar-carrier", 0.0, -1.0, 90.0),
        robot("c2", "spar-carrier", 2.0, -1.0),
    ],
    "parts": [spar("spar", 0.0, -0.3)],
}


@goal
def errand(ctx):
    yield move_to("c2", 2.5, 0.5, math.pi / 2)  # c2 drives off and turns
    yield translate("c1", 0.0, 0.41)  # c1's gripper onto the spar
    yield grab("c1", "spar")
    yield translate("c1", 1.0, 0.0)  # and carries it


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, Any]:
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    with Stack(SCENARIO, record=str(path), client="test.exec") as stack:
        stack.run(errand())
        final = stack.world()
    return path, final


def check(schema: dict, value: Any, where: str) -> None:
    """A JSON Schema check of what json_schema emits (type, properties, items, anyOf...)."""
    if "anyOf" in schema:
        errors = []
        for option in schema["anyOf"]:
            try:
                check(option, value, where)
                return
            except AssertionError as exc:
                errors.append(str(exc))
        raise AssertionError(f"{where}: {value!r} matches no option ({errors})")
    if "enum" in schema:
        assert value in schema["enum"], f"{where}: {value!r} not in {schema['enum']}"
    kind = schema.get("type")
    types = {
        "object": dict,
        "array": list,
        "string": str,
        "boolean": bool,
        "null": type(None),
        "integer": int,
        "number": (int, float),
    }
    if kind is not None:
        assert isinstance(value, types[kind]), f"{where}: {value!r} is not {kind}"
        if kind in ("integer", "number"):
            assert not isinstance(value, bool), f"{where}: {value!r} is a bool"
    if kind == "object":
        for key in schema.get("required", []):
            assert key in value, f"{where}: missing {key}"
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                check(sub, value[key], f"{where}.{key}")
    if kind == "array":
        for i, item in enumerate(value):
            if "prefixItems" in schema:
                check(schema["prefixItems"][i], item, f"{where}[{i}]")
            elif "items" in schema:
                check(schema["items"], item, f"{where}[{i}]")


def test_a_recording_is_mcap_with_a_json_schema_for_every_message(recording) -> None:
    path, final = recording
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None  # indexed, complete
        schemas = {s.id: s for s in summary.schemas.values()}
        channels = list(summary.channels.values())
        assert {c.topic for c in channels} >= {"sim.Poses", "sim.Velocity", "sim.Layout"}
        for c in channels:
            assert c.message_encoding == "json"
            assert schemas[c.schema_id].encoding == "jsonschema"
        poses, times, checked = 0, [], 0
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            data = json.loads(message.data)
            check(json.loads(schema.data), data, channel.topic)
            checked += 1
            if channel.topic == "sim.Poses":
                poses += 1
                times.append(data["_sim_time"])
    print(checked, poses, final.step)
    assert checked == summary.statistics.message_count
    # One pose snapshot per lockstep step, in simulated-time order, to the last: the one
    # the world was read at, or the step the simulator took while the stop came (what it
    # sends as it stops is no longer lost at its close).
    assert len(set(times)) in (final.step + 1, final.step + 2)
    assert poses in (len(set(times)), len(set(times)) + 1)
    assert times == sorted(times)
    assert final.time - 1e-9 <= times[-1] <= final.time + 0.02 + 1e-9


def test_the_scene_from_the_recording_ends_where_the_world_did(recording) -> None:
    from ipc.mcap import read_mcap

    path, final = recording
    scene = Scene()
    for r in read_mcap(path):
        scene.apply(r.topic, r.data)
    for r in final.robots:
        assert scene.robots[r.name].pose.distance(Pose(r.x, r.y, r.theta)) < 1e-9
    (part,) = final.parts
    assert abs(scene.parts["spar"].pose.x - part.x) < 1e-9 and scene.parts["spar"].holders
    assert scene.robots["c2"].trail[0] == pytest.approx((2.0, -1.0))


def test_render_writes_snapshots_an_animation_a_gantt_chart_and_trajectories(
    recording, tmp_path
) -> None:
    path, _ = recording
    out = render(path, tmp_path, snapshots=3, frame_every=1.0)
    print(out)
    shots = [Image.open(p) for p in out["snapshots"]]
    assert len(shots) == 3 and all(s.size == shots[0].size for s in shots)
    # The robots moved: the first and the last picture differ.
    assert shots[0].convert("RGB").tobytes() != shots[-1].convert("RGB").tobytes()
    gif = Image.open(out["animation"])
    assert gif.n_frames == out["frames"] > 3
    for name in ("gantt", "trajectories"):
        assert Image.open(out[name]).size[0] > 500
    assert out["robots"] == ["c1", "c2"]


def test_render_refuses_a_file_that_is_not_a_recording(tmp_path) -> None:
    bad = tmp_path / "run.mcap"
    bad.write_bytes(b"not an mcap file")
    r = subprocess.run(
        [sys.executable, "-m", "syndicate.cli", "render", str(bad), "--out", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 1 and "not a readable MCAP file" in r.stdout


def test_replay_republishes_the_same_messages_on_the_bus(recording, central_thread) -> None:
    from ipc.mcap import read_mcap

    path, _ = recording
    central, address = central_thread
    recorded = [r.data for r in read_mcap(path) if r.topic == "sim.Poses"]
    got: list[Poses] = []
    with ipc.Module("replayed", address) as sub, ipc.Module("replay", address) as pub:
        sub.subscribe(Poses, lambda m, e: got.append(m))
        # The subscription reaches central in its own time (on a loaded machine, after
        # hundreds of the replay's messages had gone: 127 of 579 came): a probe, until
        # one arrives, so that the replay starts with the subscriber there.
        probe = Poses(time=-1.0, step=-1, robots=[])
        deadline = time.monotonic() + 30
        while not got and time.monotonic() < deadline:
            pub.publish(probe)
            sub.listen(0.1)
        got.clear()
        # The subscriber reads while the replay plays (each module in one thread): left
        # unread until the replay was over, 1,754 messages at a thousand times the speed
        # filled its queue on a loaded machine, and central dropped the rest (80 of 580
        # poses came, in a fresh clone's suite).
        played: dict = {}
        player = threading.Thread(
            target=lambda: played.update(play(path, speed=1000.0, bus=pub)), daemon=True
        )
        player.start()
        # Read until every pose has come, or 30 s after the replay ended: central, a
        # thread of this process, may be seconds behind on a loaded machine (a wait of
        # one quiet second after the replay saw 182 of 579 in a fresh clone's suite).
        until = math.inf
        while len(got) < len(recorded) and time.monotonic() < until:
            sub.listen(0.05)
            if until == math.inf and not player.is_alive():
                until = time.monotonic() + 30.0
        player.join(30)
        assert not player.is_alive(), "the replay did not end"
        counts = played
    print(counts, "central dropped", dict(central.dropped))
    got = [m for m in got if m.time >= 0.0]  # any late probe aside
    assert len(got) == len(recorded) and counts["published"] >= len(recorded), (
        f"{len(got)} of {len(recorded)} came; central dropped {dict(central.dropped)}"
    )
    assert [m.time for m in got] == [d["time"] for d in recorded]
    assert got[-1].robots[1].x == recorded[-1]["robots"][1]["x"]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_the_viewer_runs_headless_and_writes_its_frames(tmp_path, mode) -> None:
    frames = tmp_path / "frames"
    args = ("--headless", "--frames", str(frames), "--every", "1.0")
    with Stack(SCENARIO, mode=mode, client="test.exec", view=True, view_args=args) as stack:
        assert "viewer" in stack.components  # the run waited for it
        stack.run(errand())
    assert (frames / "final.png").exists()
    assert len(list(frames.glob("frame-*.png"))) >= 3


def test_a_part_set_down_by_its_holders_lift_is_placed_and_a_dropped_one_is_not() -> None:
    def state(lifts: dict[str, bool], holders: dict[str, list[str]]) -> dict:
        robots = [
            {
                "name": n,
                "kind": "rib-carrier",
                "x": 0.0,
                "y": 0.0,
                "theta": 0.0,
                "lift_up": up,
                "holding": [],
            }
            for n, up in lifts.items()
        ]
        parts = [
            {
                "name": p,
                "kind": "rib",
                "x": 1.0,
                "y": 0.0,
                "theta": 0.0,
                "holders": h,
                "disagreement": 0.0,
            }
            for p, h in holders.items()
        ]
        return {"state": {"time": 0.0, "step": 0, "robots": robots, "parts": parts}}

    scene = Scene()
    scene.apply("sim.WorldChanged", state({"a": True, "b": True}, {"r1": ["a"], "r2": ["b"]}))
    # a lowers its lift (setting r1 down) while b lets go of r2 with its lift up.
    scene.apply("sim.WorldChanged", state({"a": False, "b": True}, {"r1": [], "r2": []}))
    assert scene.parts["r1"].placed and not scene.parts["r2"].placed


def test_a_recording_cut_short_is_read_up_to_its_last_complete_chunk(recording, tmp_path) -> None:
    from ipc.mcap import read_mcap

    path, _final = recording
    whole = list(read_mcap(path))
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])  # central killed part way: no summary
    said: list[tuple[int, str]] = []
    got = list(read_mcap(cut, on_truncated=lambda n, why: said.append((n, why))))
    assert said and said[0][0] == len(got)
    # Most of it is there, in order, the same as in the whole file.
    assert 0.3 * len(whole) < len(got) < len(whole)
    assert [r.log_time for r in got] == sorted(r.log_time for r in got)
    assert got[: len(got) // 2] == whole[: len(got) // 2]
    # render says so, and draws what there is.
    r = subprocess.run(
        [sys.executable, "-m", "syndicate.cli", "render", str(cut), "--out", str(tmp_path / "r")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "the recording is truncated" in r.stdout and "messages recovered" in r.stdout


def test_render_mp4_without_ffmpeg_is_an_error_not_a_gif(recording, tmp_path) -> None:
    from matplotlib.animation import FFMpegWriter

    if FFMpegWriter.isAvailable():
        pytest.skip("ffmpeg is installed here: --mp4 works")
    path, _final = recording
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "syndicate.cli",
            "render",
            str(path),
            "--mp4",
            "--out",
            str(tmp_path / "r"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1 and "--mp4: ffmpeg is not installed" in r.stdout
    assert not (tmp_path / "r" / "run.gif").exists()
