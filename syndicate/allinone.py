"""Everything in one process: the simulator, every robot's components and the leader.

Run: ``python -m syndicate.allinone --scenario FILE [--mode lockstep] [--report FILE]``.
The components are the same as in the 23-process layout, each with its own
bus module; the main thread serves them all in one loop, and the simulator's
clock loop runs in a thread of its own (its lockstep barrier waits for the
others, so it cannot share their loop).

With ``--central-here`` central runs here too, in a thread: at ``--central`` for the
processes outside (the launcher, a viewer, a robot of its own) and over ``inproc://`` for
the modules in here. In lockstep a step is one chain (the simulator's poses, central, the
modules, central, the simulator), and a hop over inproc skips the ZeroMQ I/O threads and
central's process wake-up: the default world's lockstep run takes 70 to 80 s against 91
to 93 s with central a process of its own, with the same report (docs/performance.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading

import ipc
import ipc.central
from behaviors.blocks import Behaviors
from behaviors.controller import Controller
from ipc.child import CPU_CHOICES, cpu_choice_argument, run_on_one_cpu
from simulator import messages as S
from simulator.model import load_scenario
from simulator.process import Simulator
from simulator.world import World
from syndicate.agent import serve as serve_agent
from syndicate.leader import Leader, add_real_arguments, real_roles
from syndicate.planner.process import Planner


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.allinone")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--wait-for", default="", help="also wait for these modules (the caller)")
    ap.add_argument("--report", default="")
    ap.add_argument("--world", default="", help="a world folder (default: the package's world)")
    add_real_arguments(ap)
    ap.add_argument("--central", default=None)
    ap.add_argument(
        "--apart", default="", help="robots not in this process (each in one of its own)"
    )
    ap.add_argument(
        "--central-here",
        action="store_true",
        help="run central in this process, at --central for the processes outside and over "
        "inproc:// for the modules in here (with central's own options, below)",
    )
    ap.add_argument(
        "--cpu",
        type=cpu_choice_argument,
        default="auto",
        help=f"where this process runs, its threads with it: {CPU_CHOICES}. auto, the "
        "default: in lockstep, bound to the CPU it starts on (its modules hand each step "
        "along a chain under one GIL, and a hand-over to another core costs a wake-up); in "
        "realtime, free. none: free",
    )
    ipc.central.add_arguments(ap, address=False)
    args = ap.parse_args(argv)
    if args.cpu != "none" and (args.cpu != "auto" or args.mode == "lockstep"):
        # Before the modules' threads and ZeroMQ's start: they inherit the binding.
        run_on_one_cpu(None if args.cpu == "auto" else int(args.cpu))
    central = None
    address = args.central
    if args.central_here:
        inner = f"inproc://central-{os.getpid()}"
        try:
            central = ipc.central.from_arguments(args, args.central, also_at=(inner,))
        except ValueError as exc:
            print(f"central: {exc}", file=sys.stderr)
            return 2
        central.start()
        print(f"central: listening at {central.address}", flush=True)
        address = inner
    try:
        return _run(args, address)
    finally:
        if central is not None:
            central.stop()  # last: a module's goodbye waits for central's answer


def _run(args: argparse.Namespace, address: str | None) -> int:
    scenario = load_scenario(args.scenario)
    lock = args.mode == "lockstep"
    modules: list[ipc.Module] = []
    executives = []
    apart = {n for n in args.apart.split(",") if n}
    for spec in scenario.robots:
        if spec.name in apart:
            continue
        ctl = ipc.Module(
            f"{spec.name}.controller", address, clock=ipc.lockstep_clock(lock, S.OwnPose)
        )
        beh = ipc.Module(f"{spec.name}.behaviors", address, clock=ipc.lockstep_clock(lock))
        Controller(ctl, spec.name, spec.kind, scenario.step)
        Behaviors(beh, spec.name, drive=spec.kind.drive)
        S.answer_ready(ctl)
        S.answer_ready(beh)
        agent, ex = serve_agent(spec.name, args.mode, address)
        modules += [ctl, beh, agent]
        executives.append(ex)
    lead_bus = ipc.Module("leader", address, clock=ipc.lockstep_clock(lock))
    leader = Leader(
        lead_bus, args.report, args.world, real_roles(args), args.tree, args.ladders, args.planned
    )
    modules.append(lead_bus)
    planner = None
    if args.planned:  # the planning layer, in this process too
        plan_bus = ipc.Module("planner", address, clock=ipc.lockstep_clock(lock))
        planner = Planner(plan_bus, leader.site, args.detail, args.budget)
        modules.append(plan_bus)

    sim_bus = ipc.Module("simulator", address, clock=ipc.lockstep_clock(lock))
    sim = Simulator(sim_bus, World(scenario), args.mode)
    names = {m.name for m in modules} | {n for n in args.wait_for.split(",") if n}
    failure: list[BaseException] = []

    def clock() -> None:
        try:
            sim.wait_ready(names)
            sim.run()
        except BaseException as exc:  # reported by the main thread
            failure.append(exc)
        finally:
            sim_bus.close()

    thread = threading.Thread(target=clock, name="simulator-clock", daemon=True)
    thread.start()

    def tick() -> None:
        for ex in executives:
            ex.run_agenda()  # serve() services its module
        if planner is not None:
            planner.poll()
        leader.poll()

    def loop() -> None:
        ipc.serve(modules, until=lambda: leader.code is not None or bool(failure), tick=tick)

    ipc.run(modules, loop)
    thread.join(timeout=5)
    if failure:
        print(f"allinone: the simulator stopped: {failure[0]}", file=sys.stderr)
        return 1
    return leader.code if leader.code is not None else 130


if __name__ == "__main__":
    sys.exit(main())
