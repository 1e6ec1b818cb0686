"""A running system under a local attacker: forged commands to the robots and a forged stop
are refused by central's permissions (the launcher's), and the run goes on as if they had
never been sent. (Before: one forged VelocityCommand broke the demo, and a forged
StopRequest made the simulator exit.)"""

from __future__ import annotations

import time

import pytest

import ipc
from behaviors.messages import Goal
from simulator import messages as S
from syndicate.launcher import Stack
from tests.syndicate.test_view import SCENARIO, errand


@pytest.mark.timeout(300)
def test_forged_commands_and_a_forged_stop_are_refused_and_the_run_goes_on() -> None:
    with Stack(SCENARIO, client="test.exec") as stack:
        evil = ipc.Module("evil", stack.address)
        # Named as a robot's controller (and behaviors), of a robot that is not c1: a right
        # given to one robot's parts is no right over another's.
        other = ipc.Module("c9.controller", stack.address)
        other_beh = ipc.Module("c9.behaviors", stack.address)
        try:
            # Full speed to c1's wheels, and a stop to the simulator.
            for _ in range(10):
                evil.publish(S.VelocityCommand("c1", 1.0, 0.0, 2.0, 0, time.time()))
                other.publish(S.VelocityCommand("c1", 1.0, 0.0, 2.0, 0, time.time()))
                other_beh.publish(Goal(99, "c1", "line", dx=5.0), to="c1.controller")
                evil.publish(S.Poses(0.0, 0, [S.RobotPose("c1", 9.0, 9.0, 0.0)], time.time()))
                own = S.OwnPose(0.0, 0, S.RobotPose("c1", 9.0, 9.0, 0.0), time.time())
                evil.publish(own, to="c1.controller")
            t0 = time.monotonic()
            with pytest.raises(ipc.QueryError, match="not permitted"):
                evil.query(S.StopRequest(), to="simulator", timeout=10)
            assert time.monotonic() - t0 < 5
            # Nor can it take a controller's name: the name is bound to its connection.
            with pytest.raises(ipc.ConnectError, match="already in use"):
                ipc.Module("c1.controller", stack.address, connect_timeout=5)
        finally:
            evil.close()
            other.close()
            other_beh.close()
        stack.run(errand())
        final = stack.world()
        central_log = stack.log("central")
    robots = {r.name: r for r in final.robots}
    # Where the errand, and only the errand, took them.
    assert robots["c1"].x == pytest.approx(1.0, abs=0.005)
    assert robots["c1"].y == pytest.approx(-0.59, abs=0.005)
    assert robots["c2"].x == pytest.approx(2.5, abs=0.005)
    assert robots["c2"].y == pytest.approx(0.5, abs=0.005)
    # And when: the same lockstep run as without the attack (578 steps, 11.56 s).
    assert final.step == 578 and final.time == pytest.approx(11.56)
    assert "a message from evil refused (may not send 'sim.Velocity')" in central_log
    assert "a message from evil refused (may not send 'sim.Stop')" in central_log
    assert "a message from evil refused (may not send 'sim.Poses')" in central_log
    assert "a message from evil refused (may not send 'sim.OwnPose')" in central_log
    assert "from c9.controller refused (may not send 'sim.Velocity' for 'c1')" in central_log
    assert "from c9.behaviors refused (may not send 'ctl.Goal' for 'c1')" in central_log


@pytest.mark.timeout(300)
def test_a_run_with_curve_lets_in_its_own_keys_only(monkeypatch) -> None:
    monkeypatch.delenv(ipc.KEYS_ENV, raising=False)
    with Stack(SCENARIO, client="test.exec", curve=True) as stack:
        assert stack.keys is not None
        assert sorted(p.stem for p in stack.keys.glob("*.key")) == [
            "c1",
            "c2",
            "central",
            "leader",
            "planner",
            "simulator",
            "test",
        ]
        with pytest.raises(ipc.ConnectError, match="did not answer"):
            ipc.Module("evil", stack.address, connect_timeout=1.5)
        stack.run(errand())
        final = stack.world()
    robots = {r.name: r for r in final.robots}
    assert robots["c1"].x == pytest.approx(1.0, abs=0.005)
    assert final.step == 578


@pytest.mark.timeout(300)
def test_a_realtime_run_goes_on_after_central_is_killed_and_restarted() -> None:
    import os
    import signal
    import threading

    with Stack(SCENARIO, mode="realtime", client="test.exec") as stack:
        first = stack.pids["central"]
        killer = threading.Timer(3.0, os.kill, (first, signal.SIGKILL))
        killer.start()
        try:
            stack.run(errand(), timeout=120)
        finally:
            killer.cancel()
        final = stack.world()
        assert stack.central_restarts == 1 and stack.pids["central"] != first
        sim_log = stack.log("simulator")
        lost = [stack.bus.name, "simulator"]
    robots = {r.name: r for r in final.robots}
    # The errand finished where it always does, after the robots stood still meanwhile.
    assert robots["c1"].x == pytest.approx(1.0, abs=0.005)
    assert robots["c1"].y == pytest.approx(-0.59, abs=0.005)
    assert robots["c2"].x == pytest.approx(2.5, abs=0.005)
    assert robots["c2"].y == pytest.approx(0.5, abs=0.005)
    assert "central lost: every robot stopped" in sim_log, lost
