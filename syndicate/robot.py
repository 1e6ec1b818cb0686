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
    return ipc.run([ctl, beh, agent], tick=lambda: ex.step(0))


if __name__ == "__main__":
    sys.exit(main())
