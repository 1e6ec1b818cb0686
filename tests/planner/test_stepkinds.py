"""A new kind of planning step is one entry in the table (syndicate.planner.stepkinds): its
duration, its place in the chart and the leader's task for it follow from that entry."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest

from simulator.model import DataError
from syndicate.planner import STEP_KINDS, Step, greedy, load_durations, make_problem, step_kind
from syndicate.planner.process import task_of
from syndicate.planner.show import gantt, table
from syndicate.planner.validity import problems
from syndicate.site import load_site
from tdl import command
from tests.conftest import ROOT


@command
def inspect_ribs(ctx, station: str, rib: str, inspector: str):
    """A user's step: the catcher looks the rib over once it is in."""


@pytest.fixture
def inspection() -> Iterator[str]:
    step_kind(
        "inspect", "#17becf", lambda st, part, n: inspect_ribs(st, part, n[0]), default_s=12.5
    )
    try:
        yield "inspect"
    finally:
        del STEP_KINDS["inspect"]


def test_a_new_step_kind_is_one_entry(inspection, tmp_path) -> None:
    assert load_durations()["inspect"] == (12.5, {})  # not in durations.json: its default
    problem = make_problem(load_site(None))
    inserted = "Station1:insert:rib-5"
    catcher = next(r for r in problem.roles if r.endswith(":catcher"))
    step = Step("Station1:inspect:rib-5", "Station1", "inspect", "rib-5", (catcher,), 12.5,
                (inserted,))  # fmt: skip
    problem.steps[step.id] = step
    p = greedy(problem)
    assert problems(problem, p) == []
    assert p.start[step.id] >= p.start[inserted] + problem.steps[inserted].duration - 1e-9
    assert p.makespan >= p.start[step.id] + 12.5 - 1e-9
    call = task_of(problem, p, step.id, "full")
    assert call.task.name.endswith(".inspect_ribs")
    assert call.args == ("Station1", "rib-5", "rib-catcher-1")
    assert "Station1:inspect:rib-5" in table(problem, p)
    assert gantt(problem, p, tmp_path / "plan.png").stat().st_size > 0


def test_a_kind_twice_or_a_negative_default_is_refused(inspection) -> None:
    with pytest.raises(ValueError, match="known already"):
        step_kind("inspect", "#000000", lambda st, part, n: None)
    with pytest.raises(ValueError, match="default_s must be >= 0"):
        step_kind("weigh", "#000000", lambda st, part, n: None, default_s=-1.0)
    assert "weigh" not in STEP_KINDS


def test_every_kind_of_the_table_has_a_duration_and_the_data_no_other(tmp_path) -> None:
    durations = load_durations()
    assert set(durations) - {"speed"} == set(STEP_KINDS)
    doc = json.loads((ROOT / "syndicate" / "data" / "durations.json").read_text())
    doc["steps"]["weld"] = {"default_s": 3.0}  # no such kind: refused, not ignored
    path = tmp_path / "durations.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"steps\.weld: expected a kind of step \(fetch_spar"):
        load_durations(path)
