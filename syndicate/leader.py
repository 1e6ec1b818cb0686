"""The leader: the group-level executive that runs the assembly and writes the run report.

Run: ``python -m syndicate.leader [--mode lockstep] [--report FILE]``. It
spawns :func:`syndicate.tasks.assemble_wing_ladder` before it says it is ready
(so in lockstep the first step sees it), runs it on the simulated clock, then
publishes the run report, stops the simulator and exits (1 if the assembly failed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import ipc
import syndicate.tasks as tasks
from ipc import ClockTick
from simulator.geometry import wrap
from simulator.messages import StopRequest, WorldQuery, answer_ready
from syndicate.fleet import Fleet
from syndicate.messages import Report
from syndicate.world import load_world
from tdl import Executive, UnhandledFailure


def report(
    lead: tasks.LeaderState, bus: ipc.Module, wall_s: float, ok: bool, error: str = ""
) -> dict:
    state = bus.query(WorldQuery(), to="simulator", timeout=10)
    factory, ladder = lead.world.factory, lead.world.ladder
    errors_mm, errors_deg = {}, {}
    for p in state.parts:
        if p.kind != "spar":
            continue
        goal = factory.assembled(ladder.part(p.name))
        errors_mm[p.name] = round(math.hypot(p.x - goal.x, p.y - goal.y) * 1000, 6)
        errors_deg[p.name] = round(abs(math.degrees(wrap(p.theta - goal.theta))), 6)
    return {
        "ok": ok,
        "error": error,
        "sim_seconds": round(state.time, 6),
        "wall_seconds": round(wall_s, 3),
        "steps": state.step,
        "unintended_collisions": state.collisions,
        "max_holder_disagreement_mm": round(state.max_disagreement * 1000, 6),
        "max_formation_deviation_mm": round(state.max_formation_deviation * 1000, 6),
        "spar_errors_mm": errors_mm,
        "spar_errors_deg": errors_deg,
        "ribs_installed": 0,
        "per_step": lead.steps,
        "robots": lead.fleet.table(),
    }


class Leader:
    """The leader on a bus module: starts the assembly at the first clock tick; when it is
    over, publishes (and writes) the run report and stops the simulator.

    Cooperative: :meth:`poll` does what is due without blocking, so the leader can
    share a process loop with other modules (the one-process placement).
    """

    def __init__(self, bus: ipc.Module, report_file: str = "") -> None:
        self.bus, self.report_file = bus, report_file
        world = load_world()
        self.executive = Executive(bus, agent_timeout=10.0)
        tasks.LEADER = tasks.LeaderState(world, Fleet.of(world.factory, world.roster), bus)
        self.root: Any = None
        self.code: int | None = None  # set when finished: 0 ok, 1 the assembly failed
        self.t0 = 0.0
        bus.subscribe(ClockTick, self._begin)
        answer_ready(bus)

    def _begin(self, tick: ClockTick, env: ipc.Envelope) -> None:
        # The assembly starts with the clock (the first tick): deterministic, and after
        # the launcher is listening.
        if self.root is None:
            self.t0 = time.monotonic()
            self.root = self.executive.spawn(tasks.assemble_wing_ladder())

    def poll(self) -> None:
        """Run what is due; once the assembly has ended, report and stop the simulator."""
        self.executive.step(0)
        if self.root is None or not self.root.done or self.code is not None:
            return
        assert tasks.LEADER is not None
        wall = time.monotonic() - self.t0
        try:
            self.executive.raise_failure(self.root)
            data, self.code = report(tasks.LEADER, self.bus, wall, True), 0
        except UnhandledFailure as exc:
            data, self.code = report(tasks.LEADER, self.bus, wall, False, str(exc)), 1
        text = json.dumps(data, indent=2)
        if self.report_file:
            with open(self.report_file, "w") as f:
                f.write(text + "\n")
        self.bus.publish(Report(text))
        self.bus.query(StopRequest(), to="simulator", timeout=10)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.leader")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--report", default="")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    bus = ipc.Module(
        "leader", args.central, clock=ipc.SimClock() if args.mode == "lockstep" else None
    )
    leader = Leader(bus, args.report)

    def loop() -> None:
        while leader.code is None:
            bus.listen(0.05)
            leader.poll()

    ipc.run(bus, loop)
    return leader.code if leader.code is not None else 130


if __name__ == "__main__":
    sys.exit(main())
