"""Whole assemblies with roles played by the physical-robot stand-in, switched mid-assembly.

One lockstep run (the stand-ins stepped with the simulation, so it is deterministic and
fast), on a world other than the default (three ribs): the rib-catcher played by one
stand-in from the first post attachment on, and a spar-carrier by another from the carry
in formation on. The one-process placement: the stand-ins are processes of their own all
the same.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT


@pytest.fixture(scope="module")
def hybrid(tmp_path_factory) -> dict:
    report = tmp_path_factory.mktemp("hybrid") / "report.json"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "syndicate.cli",
            "demo",
            "--placement",
            "one",
            "--world",
            str(ROOT / "examples" / "worlds" / "three-ribs"),
            "--real",
            "rib-catcher-1=realbot-1@post attachment",
            "--real",
            "spar-carrier-1=realbot-2@carrying in formation",
            "--report",
            str(report),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    print(p.stdout[-3000:], p.stderr[-3000:])
    assert p.returncode == 0
    assert "starting 3 processes (one, lockstep)" in p.stdout
    return json.loads(report.read_text())


@pytest.mark.timeout(900)
def test_the_assembly_completes_with_two_roles_played_by_stand_ins(hybrid) -> None:
    data = hybrid
    assert data["ok"] and data["ribs_installed"] == 3
    assert data["unintended_collisions"] == 0 and data["collisions"] == []
    assert max(data["rib_errors_mm"].values()) <= 2.0
    assert max(data["spar_errors_mm"].values()) <= 2.0
    # The carry with a real member kept its shape.
    assert data["max_formation_deviation_mm"] <= 5.0
    steps = {(s["step"], s["detail"]): s for s in data["per_step"]}
    catcher, carrier = data["real"]["rib-catcher-1"], data["real"]["spar-carrier-1"]
    # Each switched at its step, onto the real robot's pose with under a millimetre's jump.
    assert catcher["real"] == "realbot-1" and catcher["from_step"] == "post attachment"
    attach = steps[("post attachment", "rib-1")]
    assert attach["sim_start"] <= catcher["switched_at_s"] <= attach["sim_end"]
    carry = [s for (name, _), s in steps.items() if name == "carrying in formation"]
    assert min(s["sim_start"] for s in carry) <= carrier["switched_at_s"]
    assert carrier["switched_at_s"] <= max(s["sim_end"] for s in carry)
    assert catcher["switch_jump_mm"] < 1.0 and carrier["switch_jump_mm"] < 1.0
    # The stand-ins' clocks (1000 s ahead, 50 ppm fast), as the simulator estimated them
    # from exchanged timestamps; the catcher still tracks its stand-in at the end.
    assert catcher["clock_offset_s"] == pytest.approx(1000.0, abs=0.01)
    assert catcher["clock_rate"] - 1 == pytest.approx(50e-6, abs=5e-6)
    assert catcher["clock_sd_ms"] < 1.0 and catcher["odometry_age_ms"] <= 40.0


@pytest.mark.timeout(900)
def test_a_differential_stand_in_plays_the_rib_catcher_through_the_whole_assembly(
    suite_runs,
) -> None:
    # The default world, the catcher's role planned for a differential base from the
    # start (its travel turns to face each line; it comes straight in to its posts), its
    # stand-in a differential drive switched in at the first post attachment.
    run = suite_runs.result("hybrid:diff-drive")
    data = run.report
    assert run.code == 0, run.out[-3000:]
    assert data["ok"] and data["ribs_installed"] == 5
    assert data["unintended_collisions"] == 0 and data["collisions"] == []
    assert max(data["rib_errors_mm"].values()) <= 2.0
    assert max(data["spar_errors_mm"].values()) <= 2.0
    catcher = data["real"]["rib-catcher-1"]
    assert catcher["drive"] == "differential" and catcher["from_step"] == "post attachment"
    assert catcher["switched_at_s"] > 0 and catcher["switch_jump_mm"] < 1.0
    # No command asked a base for more than its limits, nor for what it could not do.
    assert data["guard"]["max_command_over_limit"] <= 1.0 + 1e-6
    assert data["guard"]["lateral_dropped"] == 0


def test_a_role_a_differential_base_cannot_play_is_refused_before_the_run() -> None:
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "syndicate.cli",
            "demo",
            "--real",
            "spar-carrier-2=realbot-1",
            "--real-kind",
            "diff-drive",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2
    assert "spar-carrier-2 cannot be played so" in p.stdout + p.stderr
    assert "sideways of its heading" in p.stdout + p.stderr
    assert "starting" not in p.stdout  # nothing was started
