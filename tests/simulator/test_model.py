"""Data files: loaded once, validated, errors naming the file and the field."""

from __future__ import annotations

import json
import math

import pytest

from simulator import DataError, load_kinds, load_scenario
from tests.conftest import ROOT


def write(tmp_path, doc) -> str:
    p = tmp_path / "scenario.json"
    p.write_text(json.dumps(doc))
    return str(p)


def test_the_robot_kinds_load_with_their_units_converted() -> None:
    kinds = load_kinds()
    assert set(kinds) == {"spar-carrier", "rib-carrier", "rib-catcher", "diff-drive"}
    k = kinds["spar-carrier"]
    assert k.max_speed == 0.5 and k.max_turn_rate == pytest.approx(math.radians(45))
    assert kinds["rib-carrier"].lift and not k.lift
    assert kinds["rib-catcher"].tooling == "target" and kinds["rib-catcher"].arm
    assert kinds["diff-drive"].drive == "differential" and k.drive == "omni"


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({}, "document.robots: missing"),
        ({"robots": []}, "robots: expected a non-empty list"),
        (
            {"robots": [{"name": "a", "kind": "submarine", "pose": {"x_m": 0, "y_m": 0}}]},
            "robots[0].kind: expected one of diff-drive, rib-carrier, rib-catcher, spar-carrier, "
            "got 'submarine'",
        ),
        (
            {
                "robots": [
                    {
                        "name": "a",
                        "kind": "rib-carrier",
                        "pose": {"x_m": 0, "y_m": 0, "theta_deg": "north"},
                    }
                ]
            },
            "robots[0].pose.theta_deg: expected a number, got 'north'",
        ),
        (
            {"robots": [{"name": "a", "kind": "rib-carrier", "pose": {"x_m": 0}}]},
            "robots[0].pose.y_m: missing",
        ),
        (
            {
                "robots": [{"name": "a", "kind": "rib-carrier", "pose": {"x_m": 0, "y_m": 0}}],
                "parts": [
                    {
                        "name": "s",
                        "kind": "spar",
                        "pose": {"x_m": 0, "y_m": 0},
                        "shapes": [{"box": {"center_m": [0, 0], "size_m": [2, -1]}}],
                    }
                ],
            },
            "parts[0].shapes[0].box.size_m: expected [number, number] > 0",
        ),
        (
            {
                "robots": [{"name": "a", "kind": "rib-carrier", "pose": {"x_m": 0, "y_m": 0}}],
                "settings": {"step_s": 0},
            },
            "settings.step_s: expected a number > 0, got 0",
        ),
        (
            {
                "robots": [
                    {"name": "a", "kind": "rib-carrier", "pose": {"x_m": 0, "y_m": 0}},
                    {"name": "a", "kind": "rib-carrier", "pose": {"x_m": 1, "y_m": 0}},
                ]
            },
            "robots[1].name: expected a name not used before, got 'a'",
        ),
    ],
)
def test_errors_name_the_file_and_the_field(tmp_path, doc, message) -> None:
    path = write(tmp_path, doc)
    with pytest.raises(DataError) as info:
        load_scenario(path)
    print(info.value)
    assert str(info.value).startswith(path + ": ")
    assert message in str(info.value)


def test_unreadable_and_non_json_files(tmp_path) -> None:
    with pytest.raises(DataError, match="cannot read"):
        load_scenario(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{robots: ")
    with pytest.raises(DataError, match=r"bad\.json: not JSON"):
        load_scenario(bad)


def test_a_kinds_drive_comes_from_data_and_a_bad_one_is_named(tmp_path) -> None:
    doc = json.loads((ROOT / "simulator" / "data" / "robots.json").read_text())
    shipped = {n: k.drive for n, k in load_kinds().items()}
    assert shipped.pop("diff-drive") == "differential" and set(shipped.values()) == {"omni"}
    doc["kinds"]["rib-catcher"]["drive"] = "differential"
    good = tmp_path / "robots.json"
    good.write_text(json.dumps(doc))
    assert load_kinds(good)["rib-catcher"].drive == "differential"
    doc["kinds"]["rib-catcher"]["drive"] = "tracked"
    good.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"kinds\.rib-catcher\.drive: expected one of omni, "):
        load_kinds(good)
