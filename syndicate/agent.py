"""A robot's executive: a TDL executive on the bus that runs the tasks the leader spawns on it.

Run: ``python -m syndicate.agent --robot NAME [--mode lockstep]``. Its module
is named after the robot, so ``ctx.spawn(task, on="spar-carrier-1")`` reaches it.
"""

from __future__ import annotations

import argparse
import sys

import behaviors.commands  # noqa: F401 - defines the tasks it serves (the leader spawns only these here)
import ipc
from simulator.messages import answer_ready
from syndicate.taskevents import task_events
from syndicate.usertree import load_from_env
from tdl import Executive


def serve(robot: str, mode: str, central: str | None = None) -> tuple[ipc.Module, Executive]:
    """Make a robot's executive (module and executive), ready to dispatch."""
    load_from_env()  # a user's tree: its tasks may be spawned here
    clock = ipc.lockstep_clock(mode == "lockstep")
    bus = ipc.Module(robot, central, clock=clock)
    ex = Executive(bus, agent_timeout=10.0, publish_events=task_events())
    answer_ready(bus)
    return bus, ex


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.agent")
    ap.add_argument("--robot", required=True)
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    bus, ex = serve(args.robot, args.mode, args.central)
    return ipc.run(bus, ex.dispatch)


if __name__ == "__main__":
    sys.exit(main())
