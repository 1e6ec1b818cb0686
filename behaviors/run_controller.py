"""``python -m behaviors.run_controller --scenario FILE --robot NAME``: one robot's controller
as its own process (see :mod:`behaviors.controller`)."""

from __future__ import annotations

import argparse
import sys

import ipc
from behaviors.controller import Controller
from simulator.messages import Poses, answer_ready
from simulator.model import load_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="behaviors.controller")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    spec = next((r for r in scenario.robots if r.name == args.robot), None)
    if spec is None:
        print(f"controller: no robot {args.robot!r} in {args.scenario}", file=sys.stderr)
        return 2
    clock = ipc.SimClock(Poses) if args.mode == "lockstep" else None
    bus = ipc.Module(f"{args.robot}.controller", args.central, clock=clock)
    Controller(bus, args.robot, spec.kind, scenario.step)
    answer_ready(bus)
    return ipc.run(bus)


if __name__ == "__main__":
    sys.exit(main())
