"""A new behaviour is one entry in behaviors.registry, from a module of the user's own that
every behavioral process imports ($SYNDICATE_BEHAVIORS): here a square, run in lockstep
with the simulator, the controller and the behaviours in processes of their own."""

from __future__ import annotations

import math

import pytest

from behaviors import behave
from behaviors.registry import BEHAVIORS, behavior, load_plugins
from tdl import UnhandledFailure, goal
from tests.behaviors.rig import Rig, robot


@goal
def square(ctx, name: str):
    return (yield behave(name, "square", {"side": 0.5}))


@goal
def circle(ctx, name: str):
    yield behave(name, "circle", {"radius": 1.0})


@pytest.mark.timeout(120)
def test_a_behaviour_of_a_users_module_runs_in_every_behavioral_process(
    procs, sock_dir, monkeypatch
) -> None:
    monkeypatch.setenv("SYNDICATE_BEHAVIORS", "tests.behaviors.square_behavior")
    scenario = {"robots": [robot("r1", "spar-carrier", 1.0, 1.0, 30.0)]}
    with Rig(procs, sock_dir, scenario) as rig:
        root = rig.run(square("r1"))
        assert root.achieved, rig.executive.dump()
        done = root.result
        corners = {(round(r.x, 3), round(r.y, 3)) for p in rig.poses for r in p.robots}
        # One that no module added is refused, naming the behaviours there are.
        with pytest.raises(UnhandledFailure, match=r"unknown behavior 'circle' \(known: .*square"):
            rig.run(circle("r1"))
    assert done.ok and math.hypot(done.end_x - 1.0, done.end_y - 1.0) < 1e-3
    assert abs(done.end_theta - math.radians(30)) < 1e-3  # the heading held throughout
    assert {(1.5, 1.0), (1.5, 1.5), (1.0, 1.5)} <= corners  # it went round, not nowhere


def test_a_behaviour_twice_or_of_no_sort_is_refused_and_a_bad_plugin_named() -> None:
    with pytest.raises(ValueError, match="known already"):
        behavior("move_to", goals=lambda r, a, t: [])
    with pytest.raises(ValueError, match="give goals, ask with answer, or hold_s"):
        behavior("nothing")
    assert "nothing" not in BEHAVIORS
    with pytest.raises(ImportError, match=r"\$SYNDICATE_BEHAVIORS: cannot import 'no_such_mod'"):
        load_plugins({"SYNDICATE_BEHAVIORS": "no_such_mod"})
