"""The world files' JSON Schemas (shipped in syndicate/data/schemas): the files we ship
match them, and what the loader refuses the schema refuses too."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from simulator import DataError
from syndicate.world import _data, load_world
from tests.conftest import ROOT

SCHEMAS = ROOT / "syndicate" / "data" / "schemas"
FILES = ("wing_ladder", "factory", "roster")


def errors(schema: dict, value: Any, root: dict | None = None, where: str = "$") -> list[str]:
    """What of JSON Schema these schemas use: type, enum, bounds, required, properties,
    additionalProperties, items and their count, $ref to $defs."""
    root = root or schema
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        return errors(root["$defs"][name], value, root, where)
    out: list[str] = []
    types = {
        "object": dict,
        "array": list,
        "string": str,
        "boolean": bool,
        "number": (int, float),
        "integer": int,
    }
    kind = schema.get("type")
    is_bool = isinstance(value, bool)
    if kind is not None and (
        not isinstance(value, types[kind]) or (kind in ("number", "integer") and is_bool)
    ):
        return [f"{where}: {value!r:.40} is not {kind}"]
    if "enum" in schema and value not in schema["enum"]:
        out.append(f"{where}: {value!r} not in {schema['enum']}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if "minimum" in schema and value < schema["minimum"]:
            out.append(f"{where}: {value} < {schema['minimum']}")
        if "maximum" in schema and value > schema["maximum"]:
            out.append(f"{where}: {value} > {schema['maximum']}")
        if "exclusiveMinimum" in schema and value <= schema["exclusiveMinimum"]:
            out.append(f"{where}: {value} <= {schema['exclusiveMinimum']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for key in schema.get("required", []):
            if key not in value:
                out.append(f"{where}: missing {key}")
        extra = schema.get("additionalProperties", True)
        for key, v in value.items():
            if key in props:
                out += errors(props[key], v, root, f"{where}.{key}")
            elif extra is False:
                out.append(f"{where}.{key}: not allowed")
            elif isinstance(extra, dict):
                out += errors(extra, v, root, f"{where}.{key}")
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0) or len(value) > schema.get("maxItems", 1e9):
            out.append(f"{where}: {len(value)} items")
        if "items" in schema:
            for i, v in enumerate(value):
                out += errors(schema["items"], v, root, f"{where}[{i}]")
    return out


def schema(name: str) -> dict:
    return json.loads((SCHEMAS / f"{name}.schema.json").read_text())


@pytest.mark.parametrize("name", FILES)
def test_the_shipped_files_match_their_schemas(name) -> None:
    files = [_data(f"{name}.json"), *sorted((ROOT / "examples" / "worlds").glob(f"*/{name}.json"))]
    for path in files:
        assert errors(schema(name), json.loads(path.read_text())) == [], path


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
    assert errors(schema(name), doc) != []
    (tmp_path / f"{name}.json").write_text(json.dumps(doc))
    with pytest.raises(DataError):
        load_world(directory=tmp_path)
