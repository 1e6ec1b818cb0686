"""Values that no working sender sends, on every motion topic, across processes: dropped
(or bounded) where they arrive and counted by sender; the robot never leaves its floor."""

from __future__ import annotations

import itertools
import json
import math
import time
from dataclasses import dataclass

import pytest

import ipc
from behaviors import messages as M
from ipc import protocol as P
from ipc.schema import pack
from simulator.messages import (
    OwnPose,
    Poses,
    RobotPose,
    VelocityCommand,
    WorldQuery,
    WorldState,
)
from simulator.model import load_kinds
from tests.behaviors.rig import robot
from tests.conftest import wait_until

LIMITS = load_kinds()["spar-carrier"]
BAD_TWISTS = [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1e308, 0.0, 0.0), (0.0, 0.0, -1e3)]


def _send_raw(bus: ipc.Module, msg: object) -> None:
    """Publish ``msg`` as its sender would, without the send-side check (a broken or hostile
    sender's bytes: msgpack carries NaN and infinities as they are)."""
    spec = ipc.spec_of(msg)
    fields = [getattr(msg, f) for f in spec.fields]
    if isinstance(msg, Poses):
        fields[2] = [[getattr(r, f) for f in ipc.spec_of(r).fields] for r in msg.robots]
    if isinstance(msg, OwnPose):
        fields[2] = [getattr(msg.robot, f) for f in ipc.spec_of(msg.robot).fields]
    payload = pack(fields)
    bus._send_data(P.PUB + bus._identity + bus._header() + spec.topic_field + b"\x00" + payload)


@dataclass
class BadValuesRun:
    """What one run of :func:`send_bad_values` saw."""

    world: WorldState  # the simulator's, at the end
    stats: M.ControllerStats  # the controller's
    statuses: list[M.GoalStatus]
    poses: list[Poses]
    took: float  # wall s of the capped move

    @property
    def end(self):
        return next(r for r in self.world.robots if r.name == "r1")

    @property
    def fastest(self) -> float:
        return max(
            math.dist((a.robots[0].x, a.robots[0].y), (b.robots[0].x, b.robots[0].y))
            / (b.time - a.time)
            for a, b in itertools.pairwise(self.poses)
            if b.time > a.time
        )

    @property
    def integrated(self) -> int:
        """Bad values that reached a robot's motion: velocities the simulator applied, a NaN
        goal or an unknown mode the controller took, a robot driven over its kind's speed
        or off where the one good goal took it (0 when every check held)."""
        warp = [s for s in self.statuses if s.id == 2 and s.state == "failed"]
        end = self.end
        return (
            5 * len(BAD_TWISTS) - self.world.commands_refused.get("intruder", 0)
            + (0 if self.stats.dropped_by_sender.get("intruder", 0) >= 2 else 1)
            + (0 if len(warp) == 1 else 1)
            + (0 if self.fastest <= LIMITS.max_speed * (1 + 1e-6) else 1)
            + (0 if math.isfinite(end.x) and abs(end.x - 0.5) < 1e-3 and abs(end.y) < 1e-6 else 1)
        )  # fmt: skip


def send_bad_values(procs, sock_dir) -> BadValuesRun:
    """The simulator and a controller as processes of their own, on a central without
    permissions (a deployment without them, or a sender that is permitted and broken): an
    intruder sends NaN, infinite and far-out values on each motion topic, an unknown
    mode, forged poses, and one goal asking a thousand times the kind's speed."""
    address = f"ipc://{sock_dir}/central"
    central = procs.start("-m", "ipc.central", "--address", address)
    assert central.stdout.readline().startswith("central: listening")
    scenario = sock_dir / "one.json"
    scenario.write_text(json.dumps({"robots": [robot("r1", "spar-carrier", 0.0, 0.0)]}))
    sc = ["--scenario", str(scenario), "--mode", "realtime", "--central", address]
    procs.start("-m", "behaviors.layer", *sc, "--robot", "r1", "--part", "controller")
    procs.start("-m", "simulator", *sc)
    with ipc.Module("observer", address) as bus, ipc.Module("intruder", address) as intruder:
        statuses: list[M.GoalStatus] = []
        poses: list[Poses] = []
        bus.subscribe(M.GoalStatus, lambda m, e: statuses.append(m))
        bus.subscribe(Poses, lambda m, e: poses.append(m))

        def listen() -> None:
            bus.listen(0.005)
            intruder.listen(0.005)

        for name in ("ctl.Goal", "sim.Velocity"):
            assert wait_until(lambda n=name: intruder.who_handles(n) is not None, 30, listen)
        for twist in BAD_TWISTS:  # straight to the simulator
            for _ in range(5):
                _send_raw(intruder, VelocityCommand("r1", *twist, stamp=time.time()))
        _send_raw(intruder, M.Goal(1, "r1", "line", dx=math.nan))
        intruder.publish(M.Goal(2, "r1", "warp", dx=1.0))  # an unknown mode
        # A goal that asks a thousand times the kind's speed: the kind's limits hold.
        intruder.publish(M.Goal(3, "r1", "line", dx=0.5, vmax=1000.0, amax=1000.0))
        assert wait_until(
            lambda: any(s.id == 3 and s.state == "active" for s in statuses), 30, listen
        ), statuses
        for _ in range(5):  # forged poses, while the controller listens
            forged = OwnPose(0.0, 0, RobotPose("r1", math.nan, 0.0, math.inf), time.time())
            _send_raw(intruder, forged)
        t0 = time.monotonic()
        assert wait_until(
            lambda: any(s.id == 3 and s.state == "succeeded" for s in statuses), 30, listen
        )
        took = time.monotonic() - t0
        world = bus.query(WorldQuery(), to="simulator", timeout=10)
        stats = bus.query(M.ControllerStatsQuery(), to="r1.controller", timeout=10)
    return BadValuesRun(world, stats, statuses, poses, took)


@pytest.mark.timeout(120)
def test_bad_values_on_each_motion_topic_are_dropped_and_counted(procs, sock_dir) -> None:
    run = send_bad_values(procs, sock_dir)
    world, stats, statuses, took, end = run.world, run.stats, run.statuses, run.took, run.end
    warp = [s for s in statuses if s.id == 2]
    print(
        f"simulator refused {world.commands_refused}; controller dropped "
        f"{stats.dropped_by_sender}, refused {stats.goals_refused} goal(s): {warp[0].reason!r}; "
        f"fastest {run.fastest:.4f} m/s; the capped move took {took:.2f} s"
    )
    assert world.commands_refused.get("intruder") == 5 * len(BAD_TWISTS)
    # The NaN goal, and the forged poses (queue length one: of the five, at least the last).
    assert 2 <= stats.dropped_by_sender.get("intruder", 0) <= 1 + 5
    assert stats.goals_refused == 1
    assert len(warp) == 1 and warp[0].state == "failed" and "unknown mode 'warp'" in warp[0].reason
    assert all(math.isfinite(v) for v in (end.x, end.y, end.theta))
    assert end.x == pytest.approx(0.5, abs=1e-3) and abs(end.y) < 1e-6  # goal 3 only
    assert run.fastest <= LIMITS.max_speed * (1 + 1e-6) and run.integrated == 0
    assert took >= 1.5  # 0.5 m from rest at the kind's 0.5 m/s and 0.5 m/s2: 2 s
    assert world.max_command_over_limit >= 1e3  # the intruder's were seen...
    assert world.collisions == 0
