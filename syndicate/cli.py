"""The ``syndicate`` command line."""

from __future__ import annotations

import argparse
import json
import sys


def _positive(kind: type, name: str):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="syndicate", description="Syndicate multi-robot architecture: bus, executive, demo."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("central", help="run the bus broker in the foreground")
    c.add_argument(
        "--address", help="where to listen (default $SYNDICATE_CENTRAL or tcp://127.0.0.1:1381)"
    )
    c.add_argument("--record", metavar="FILE", help="record all traffic to FILE")
    c.add_argument("--verbose", action="store_true", help="log connects and disconnects")
    d = sub.add_parser("demo", help="run the demo (for now: the bus demo across processes)")
    d.add_argument("--seconds", type=_positive(float, "--seconds"), default=3.0)
    d.add_argument("--robots", type=_positive(int, "--robots"), default=3)
    d.add_argument(
        "--pose-rate",
        type=_positive(float, "--pose-rate"),
        default=20.0,
        help="pose messages per second per robot (Hz)",
    )
    d.add_argument("--report", metavar="FILE", help="also save the run report as JSON")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "central":
        from ipc.central import main as central_main

        forwarded = []
        if args.address:
            forwarded += ["--address", args.address]
        if args.record:
            forwarded += ["--record", args.record]
        if args.verbose:
            forwarded.append("--verbose")
        return central_main(forwarded)
    if args.command == "demo":
        from syndicate.busdemo import run_demo

        report = run_demo(args.seconds, args.robots, args.pose_rate)
        if args.report:
            with open(args.report, "w") as f:
                json.dump(report, f, indent=2)
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
