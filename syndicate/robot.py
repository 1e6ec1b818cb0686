"""One robot as one process: its executive, behaviors and controller (a placement).

Run: ``python -m syndicate.robot --scenario FILE --robot NAME [--mode lockstep]``.
The components are the same as in the paper's layout (a process each); only
where they run differs.
"""

from __future__ import annotations

import argparse
import sys

import ipc
from behaviors.blocks import Behaviors
from behaviors.controller import Controller
from simulator.messages import Poses, answer_ready
from simulator.model import load_scenario
from syndicate.agent import serve as serve_agent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.robot")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--central", default=None)
    ap.add_argument(
        "--break-at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="break down at this simulated time: every component leaves the bus, the process "
        "exits (a fault to test re-planning)",
    )
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    spec = next((r for r in scenario.robots if r.name == args.robot), None)
    if spec is None:
        print(f"robot: no robot {args.robot!r} in {args.scenario}", file=sys.stderr)
        return 2
    lock = args.mode == "lockstep"
    ctl = ipc.Module(f"{spec.name}.controller", args.central, clock=ipc.lockstep_clock(lock, Poses))
    beh = ipc.Module(f"{spec.name}.behaviors", args.central, clock=ipc.lockstep_clock(lock))
    Controller(ctl, spec.name, spec.kind, scenario.step)
    Behaviors(beh, spec.name)
    agent, ex = serve_agent(spec.name, args.mode, args.central)
    for m in (ctl, beh):
        answer_ready(m)

    broken: list[float] = []
    if args.break_at is not None:
        # A timer on the executive's clock: in lockstep it keeps the clock ticking for this
        # module (an idle robot is not otherwise woken), so the fault comes on time.
        agent.call_later(args.break_at, lambda timer, now: broken.append(now))

    def tick() -> None:
        ex.run_agenda()  # serve() services its module
        if broken:
            print(f"robot: {spec.name} breaks down at {broken[0]:.2f} s", file=sys.stderr)
            raise KeyboardInterrupt  # ipc.run closes every module (each says goodbye)

    return ipc.run([ctl, beh, agent], tick=tick)


if __name__ == "__main__":
    sys.exit(main())
