"""``python -m behaviors.run_blocks --scenario FILE --robot NAME``: one robot's behavioral
process (see :mod:`behaviors.blocks`)."""

from __future__ import annotations

import argparse
import sys

import ipc
from behaviors.blocks import Behaviors
from simulator import messages as S
from simulator.model import load_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="behaviors.blocks")
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--robot", required=True)
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    if not any(r.name == args.robot for r in scenario.robots):
        print(f"behaviors: no robot {args.robot!r} in {args.scenario}", file=sys.stderr)
        return 2
    clock = ipc.SimClock() if args.mode == "lockstep" else None
    bus = ipc.Module(f"{args.robot}.behaviors", args.central, clock=clock)
    Behaviors(bus, args.robot)
    S.answer_ready(bus)
    return ipc.run(bus)


if __name__ == "__main__":
    sys.exit(main())
