"""A motion's timeout is scaled to the motion: a long move is given the time it needs, a
timeout set by the caller is kept, and one that can never begin fails in time."""

from __future__ import annotations

import pytest

from behaviors import Motion, follow, move_to, translate
from behaviors.blocks import START_ALLOWANCE_S
from behaviors.plans import Profile
from simulator.model import load_kinds
from tdl import UnhandledFailure, goal
from tests.behaviors.rig import Rig, robot

pytestmark = pytest.mark.timeout(240)


@goal
def never_begins(ctx, name: str):
    """A group share whose start never comes (10,000 s ahead)."""
    args = {"dx": 1.0, "dy": 0.0, "vmax": 0.5, "amax": 0.5, "start_time": ctx.now() + 1e4}
    yield follow(name, "line", args)


def test_a_long_move_is_given_its_time_and_a_timeout_set_by_the_caller_is_kept(procs, sock_dir):
    kind = load_kinds()["spar-carrier"]
    with Rig(procs, sock_dir, {"robots": [robot("r1", "spar-carrier", 0.0, 0.0)]}) as rig:
        far = rig.run(move_to("r1", 45.0, 0.0, 0.0)).result  # about 90 s at 0.5 m/s
        with pytest.raises(
            UnhandledFailure, match=r"timed out after 5\.0 s \(set by the request\)"
        ):
            rig.run(translate("r1", -10.0, 0.0, timeout=5.0))
        stopped = next(r for r in rig.world().robots if r.name == "r1")
        # A motion that never begins is given START_ALLOWANCE_S, not the 10,000 s it waits.
        said = rf"timed out after {START_ALLOWANCE_S:.1f} s \(scaled to the motion\)"
        with pytest.raises(UnhandledFailure, match=said):
            rig.run(never_begins("r1"))
    planned = Profile(45.0, kind.max_speed, kind.max_accel).duration
    assert isinstance(far, Motion) and far.error_m <= 1e-3
    # It took longer than the fixed 60 s every move used to have, as its plan said.
    assert far.elapsed > 60.0 and far.elapsed == pytest.approx(planned, abs=1.0)
    # Stopped where it timed out: 5 s into a 10 m move back, not at its end.
    back = Profile(10.0, kind.max_speed, kind.max_accel).at(5.0)
    assert stopped.x == pytest.approx(far.pose.x - back, abs=0.03) and abs(stopped.y) < 1e-3
