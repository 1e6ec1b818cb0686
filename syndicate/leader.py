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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.leader")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--report", default="")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    world = load_world()
    bus = ipc.Module(
        "leader", args.central, clock=ipc.SimClock() if args.mode == "lockstep" else None
    )
    ex = Executive(bus, agent_timeout=10.0)
    tasks.LEADER = tasks.LeaderState(world, Fleet.of(world.factory, world.roster), bus)
    code = 0
    started: list = []

    def begin(tick: ClockTick, env: ipc.Envelope) -> None:
        # The assembly starts with the clock (the first tick): deterministic, and after
        # the launcher is listening.
        if not started:
            started.append(ex.spawn(tasks.assemble_wing_ladder()))

    try:
        bus.subscribe(ClockTick, begin)
        answer_ready(bus)
        t0 = time.monotonic()
        ex.run_until(lambda: bool(started))
        root = started[0]
        ex.run_until(lambda: root.done)
        try:
            ex.raise_failure(root)
            data = report(tasks.LEADER, bus, time.monotonic() - t0, True)
        except UnhandledFailure as exc:
            code = 1
            data = report(tasks.LEADER, bus, time.monotonic() - t0, False, str(exc))
        text = json.dumps(data, indent=2)
        if args.report:
            with open(args.report, "w") as f:
                f.write(text + "\n")
        bus.publish(Report(text))
        bus.query(StopRequest(), to="simulator", timeout=10)
    except KeyboardInterrupt:
        code = 130
    finally:
        bus.close()
    return code


if __name__ == "__main__":
    sys.exit(main())
