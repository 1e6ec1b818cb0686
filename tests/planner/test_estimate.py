"""Step durations from each world's own floor (syndicate/planner/estimate.py): the default
world keeps what was measured on it; another floor moves each step by its own motions."""

from __future__ import annotations

import pytest

from simulator.model import load_kinds
from syndicate.layout import layout
from syndicate.planner import load_durations, make_problem
from syndicate.precheck import shuffles
from syndicate.site import generate_site
from syndicate.world import load_world
from tests.conftest import ROOT

WORLDS = ROOT / "examples" / "worlds"
KINDS = load_kinds()


def durations_of(world) -> dict[tuple[str, str], float]:
    problem = make_problem(generate_site(1, world))
    return {(s.kind, s.part.split(".", 1)[-1]): s.duration for s in problem.steps.values()}


def test_the_default_world_plans_with_the_durations_measured_on_it() -> None:
    """Its motions are the reference: every step keeps its measured duration, the shuffles
    included (the check finds a carrier in the catcher's way at ribs 2 and 4 only, where
    the run made its two)."""
    measured = load_durations()
    got = durations_of(load_world())
    assert len(got) == 4 + 1 + 5 * 6  # the spars, the staging, six steps a rib
    for (kind, part), seconds in got.items():
        default, by_part = measured[kind]
        assert seconds == pytest.approx(by_part.get(part, default)), (kind, part)
    assert [p for (k, p), s in sorted(got.items()) if k == "shuffle" and s > 0] == [
        "rib-2",
        "rib-4",
    ]


def test_a_station_further_away_makes_the_carries_and_the_ribs_trips_longer() -> None:
    """pillars is three-ribs' ladder with the station 15 m further along the link (and
    pillars in it): each carry and each rib's drive to the mouth takes at least those
    15 m at its kind's top speed more, and less than twice that; what is done at the
    station (attach, insert, detach) takes as long."""
    near, far = (
        durations_of(load_world(directory=WORLDS / "three-ribs")),
        durations_of(load_world(directory=WORLDS / "pillars")),
    )
    speed = {
        "carry_spar": KINDS["spar-carrier"].max_speed,
        "bring_rib": KINDS["rib-carrier"].max_speed,
    }
    for (kind, part), seconds in near.items():
        extra = far[kind, part] - seconds
        if kind in speed:
            at_top = 15.0 / speed[kind]
            assert at_top - 1e-6 <= extra < 2 * at_top, (kind, part, extra)
        elif kind in ("attach", "insert", "detach", "fetch_spar"):
            assert extra == pytest.approx(0.0), (kind, part)


@pytest.mark.parametrize("name", ["three-ribs", "short-close", "long-spars", "seven-ribs"])
def test_a_shuffle_is_planned_where_the_run_will_make_one_and_nowhere_else(name) -> None:
    """A ladder whose holds clear the catcher's way at a rib gets no shuffle there, and a
    ladder with no shuffle at all no spare carrier held for it."""
    world = load_world(directory=WORLDS / name)
    made = shuffles(world, KINDS, layout(world, KINDS))
    assert made is not None
    problem = make_problem(generate_site(1, world))
    planned = {s.part: s.duration for s in problem.steps.values() if s.kind == "shuffle"}
    assert set(planned) == {r.name for r in world.ladder.ribs}
    for rib, seconds in planned.items():
        assert (seconds > 0) == bool(made.get(rib)), (rib, seconds, made)
    spare = [r for r in problem.roles.values() if r.name == "spare"]
    assert bool(spare) == any(made.values())
