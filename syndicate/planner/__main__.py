"""``python -m syndicate.planner``: the planner process (see syndicate.planner.process)."""

from __future__ import annotations

import argparse
import sys

import ipc
from syndicate.planner.process import DETAILS, Planner
from syndicate.site import load_site


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.planner")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--world", default="", help="a world or site folder")
    ap.add_argument("--ladders", type=int, default=0, help="N copies of the world's ladder")
    ap.add_argument("--detail", choices=DETAILS, default="full")
    ap.add_argument("--budget", type=float, default=2.0, help="CP-SAT's deterministic seconds")
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    site = load_site(args.world or None, args.ladders or None)
    bus = ipc.Module("planner", args.central, clock=ipc.lockstep_clock(args.mode == "lockstep"))
    planner = Planner(bus, site, args.detail, args.budget)

    def loop() -> None:
        while not planner.acked:
            bus.listen(0.05)
            planner.poll()

    ipc.run(bus, loop)
    return 0


if __name__ == "__main__":
    sys.exit(main())
