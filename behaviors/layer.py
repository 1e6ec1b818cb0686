"""A robot's controller and behaviors as a process: both, or one of them (``--part``).

Placement is configuration, the code is the same: ``--part controller`` and
``--part behaviors`` give the paper's layout (a process each); the default
serves both in one process; several ``--robot`` serve several robots.

Run: ``python -m behaviors.layer --scenario FILE --robot NAME [--part controller]
[--mode lockstep]``.
"""

from __future__ import annotations

import argparse
import sys

import ipc
from behaviors.blocks import Behaviors
from behaviors.controller import Controller
from simulator.messages import OwnPose, answer_ready
from simulator.model import load_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="behaviors.layer")
    ap.add_argument("--scenario", required=True)
    ap.add_argument(
        "--robot",
        required=True,
        action="append",
        help="a robot to serve (repeat for several in this process)",
    )
    ap.add_argument(
        "--part",
        choices=("both", "controller", "behaviors"),
        default="both",
        help="which of the robot's components this process runs",
    )
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    specs = {r.name: r for r in scenario.robots}
    missing = [n for n in args.robot if n not in specs]
    if missing:
        print(f"robot: no robot {missing[0]!r} in {args.scenario}", file=sys.stderr)
        return 2
    lock = args.mode == "lockstep"
    modules: list[ipc.Module] = []
    for name in args.robot:
        if args.part in ("both", "controller"):
            ctl = ipc.Module(
                f"{name}.controller", args.central, clock=ipc.lockstep_clock(lock, OwnPose)
            )
            Controller(ctl, name, specs[name].kind, scenario.step)
            modules.append(ctl)
        if args.part in ("both", "behaviors"):
            beh = ipc.Module(f"{name}.behaviors", args.central, clock=ipc.lockstep_clock(lock))
            Behaviors(beh, name, drive=specs[name].kind.drive)
            modules.append(beh)
    for m in modules:
        answer_ready(m)
    return ipc.run(modules)


if __name__ == "__main__":
    sys.exit(main())
