"""Robots as one process: each one's executive, behaviors and controller (a placement).

Run: ``python -m syndicate.robot --scenario FILE --robot NAME [--robot NAME ...]
[--mode lockstep] [--cpu CPU]``. One robot: the ``per-robot`` placement. Several: a share
of the fleet in the ``cores`` placement, one process a core, each bound to its own. The
components are the same as in the paper's layout (a process each); only where they run
differs.
"""

from __future__ import annotations

import argparse
import sys

import ipc
from behaviors.blocks import Behaviors
from behaviors.controller import Controller
from ipc.child import CPU_CHOICES, cpu_choice_argument, run_on_one_cpu
from simulator.messages import OwnPose, answer_ready
from simulator.model import load_scenario
from syndicate.agent import serve as serve_agent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.robot")
    ap.add_argument("--scenario", required=True)
    ap.add_argument(
        "--robot", required=True, action="append", help="a robot of this process (repeatable)"
    )
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--central", default=None)
    ap.add_argument(
        "--break-at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="break down at this simulated time: every component leaves the bus, the process "
        "exits (a fault to test re-planning; a process of one robot)",
    )
    ap.add_argument(
        "--cpu",
        type=cpu_choice_argument,
        default="none",
        help=f"where this process runs, its threads with it: {CPU_CHOICES}; default none "
        "(free); auto: bound to the CPU it starts on",
    )
    args = ap.parse_args(argv)
    if args.break_at is not None and len(args.robot) > 1:
        print("robot: --break-at is for a process of one robot", file=sys.stderr)
        return 2
    scenario = load_scenario(args.scenario)
    specs = {r.name: r for r in scenario.robots}
    missing = [n for n in args.robot if n not in specs]
    if missing:
        print(f"robot: no robot {missing[0]!r} in {args.scenario}", file=sys.stderr)
        return 2
    if args.cpu != "none":
        # Before the modules' threads and ZeroMQ's start: they inherit the binding.
        run_on_one_cpu(None if args.cpu == "auto" else int(args.cpu))
    lock = args.mode == "lockstep"
    modules: list[ipc.Module] = []
    executives = []
    for name in args.robot:
        spec = specs[name]
        ctl = ipc.Module(
            f"{name}.controller", args.central, clock=ipc.lockstep_clock(lock, OwnPose)
        )
        beh = ipc.Module(f"{name}.behaviors", args.central, clock=ipc.lockstep_clock(lock))
        Controller(ctl, name, spec.kind, scenario.step)
        Behaviors(beh, name, drive=spec.kind.drive)
        agent, ex = serve_agent(name, args.mode, args.central)
        for m in (ctl, beh):
            answer_ready(m)
        modules += [ctl, beh, agent]
        executives.append(ex)

    broken: list[float] = []
    if args.break_at is not None:
        # A timer on the executive's clock: in lockstep it keeps the clock ticking for this
        # module (an idle robot is not otherwise woken), so the fault comes on time.
        modules[2].call_later(args.break_at, lambda timer, now: broken.append(now))

    def tick() -> None:
        for ex in executives:
            ex.run_agenda()  # serve() services its module
        if broken:
            print(f"robot: {args.robot[0]} breaks down at {broken[0]:.2f} s", file=sys.stderr)
            raise KeyboardInterrupt  # ipc.run closes every module (each says goodbye)

    return ipc.run(modules, tick=tick)


if __name__ == "__main__":
    sys.exit(main())
