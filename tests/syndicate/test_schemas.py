"""The data files' JSON Schemas (shipped in syndicate/data/schemas and simulator/data/schemas):
the files we ship match them, and what the loader refuses the schema refuses too."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import pytest

from simulator import DataError
from simulator.model import load_kinds, parse_scenario
from syndicate.world import _data, load_world
from tests.conftest import ROOT

SCHEMAS = ROOT / "syndicate" / "data" / "schemas"
SIM_SCHEMAS = ROOT / "simulator" / "data" / "schemas"
FILES = ("wing_ladder", "factory", "roster")
ROBOTS = ROOT / "simulator" / "data" / "robots.json"


def schema(name: str) -> dict:
    folder = SIM_SCHEMAS if name in ("robots", "scenario") else SCHEMAS
    return json.loads((folder / f"{name}.schema.json").read_text())


def errors(name: str, doc: object) -> list[str]:
    """What the schema finds wrong with ``doc`` (checked as the draft it declares)."""
    s = schema(name)
    cls = jsonschema.validators.validator_for(s)
    cls.check_schema(s)
    return [f"{'.'.join(map(str, e.path))}: {e.message}" for e in cls(s).iter_errors(doc)]


@pytest.mark.parametrize("name", FILES)
def test_the_shipped_files_match_their_schemas(name) -> None:
    files = [_data(f"{name}.json"), *sorted((ROOT / "examples" / "worlds").glob(f"*/{name}.json"))]
    for path in files:
        assert errors(name, json.loads(path.read_text())) == [], path


def test_the_robot_kinds_and_every_worlds_scenario_match_their_schemas() -> None:
    assert errors("robots", json.loads(ROBOTS.read_text())) == []
    for folder in [
        None,
        *sorted(p for p in (ROOT / "examples" / "worlds").iterdir() if p.is_dir()),
    ]:
        world = load_world(directory=folder) if folder else load_world()
        assert errors("scenario", world.scenario(seed=1)) == [], folder


@pytest.mark.parametrize(
    ("name", "change"),
    [
        ("wing_ladder", lambda d: d["ribs"][0].update(lenght_m=0.8)),
        ("wing_ladder", lambda d: d["spars"][0].update(length_m=3300)),
        ("factory", lambda d: d["station"]["cad_origin"].update(theta_rad=0.1)),
        ("factory", lambda d: d["parking_lots"]["Parking1"].update(count=2.7)),
        ("roster", lambda d: d["robots"][0].update(kind="spar-carier")),
        ("roster", lambda d: d.update(robots=None)),
    ],
)
def test_what_the_loader_refuses_the_schema_refuses(tmp_path: Path, name, change) -> None:
    doc = json.loads(_data(f"{name}.json").read_text())
    change(doc)
    assert errors(name, doc) != []
    (tmp_path / f"{name}.json").write_text(json.dumps(doc))
    with pytest.raises(DataError):
        load_world(directory=tmp_path)


KIND = ("kinds", "rib-carrier")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda k: k.update(lfit=True),
            r"kinds\.rib-carrier\.lfit: unknown key \(did you mean 'lift'\?\)",
        ),
        (lambda k: k.pop("max_speed_m_s"), r"kinds\.rib-carrier\.max_speed_m_s: missing"),
        (
            lambda k: k.update(max_turn_rate_rad_s=0.7),
            r"max_turn_rate_rad_s: unknown key \(did you mean 'max_turn_rate_deg_s'\?\)",
        ),
        (lambda k: k.update(max_accel_m_s2=-1), r"max_accel_m_s2"),
        (
            lambda k: k["tool"]["box"].update(centre_m=[0, 0]),
            r"tool\.box\.centre_m: unknown key \(did you mean 'center_m'\?\)",
        ),
        (lambda k: k.update(lift="yes"), r"kinds\.rib-carrier\.lift: expected true or false"),
    ],
)
def test_what_the_kinds_loader_refuses_the_schema_refuses(tmp_path: Path, change, message) -> None:
    doc = json.loads(ROBOTS.read_text())
    change(doc[KIND[0]][KIND[1]])
    assert errors("robots", doc) != []
    path = tmp_path / "robots.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=message) as caught:
        load_kinds(path)
    assert str(path) in str(caught.value)  # the file, then the field


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["robots"][0]["pose"].update(theta_rad=1.0), r"theta_rad: unknown key"),
        (lambda d: d["robots"][0].pop("pose"), r"robots\[0\]\.pose: missing"),
        (
            lambda d: d["settings"].update(step_ms=20),
            r"settings\.step_ms: unknown key \(did you mean 'step_s'\?\)",
        ),
    ],
)
def test_what_the_scenario_loader_refuses_the_schema_refuses(change, message) -> None:
    doc = copy.deepcopy(load_world().scenario())
    change(doc)
    assert errors("scenario", doc) != []
    with pytest.raises(DataError, match=message):
        parse_scenario(doc, "scenario.json")


def test_an_unknown_kind_in_a_scenario_is_named_with_the_allowed_ones() -> None:
    # Not the schema's to say (the kinds are a file of their own): the loader's.
    doc = copy.deepcopy(load_world().scenario())
    doc["robots"][0]["kind"] = "rib-carier"
    with pytest.raises(
        DataError, match=r"robots\[0\]\.kind: expected one of diff-drive, rib-carrier, rib-catcher"
    ):
        parse_scenario(doc, "scenario.json")
