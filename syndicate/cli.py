"""The ``syndicate`` command line."""

from __future__ import annotations

import argparse
import json
import sys

from syndicate.options import RunOptions, positive


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="syndicate", description="Syndicate multi-robot architecture: bus, executive, demo."
    )
    from syndicate import __version__

    parser.add_argument("--version", action="version", version=f"syndicate {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser(
        "central", help="run the bus broker in the foreground (options: syndicate central -h)"
    )
    c.add_argument("args", nargs=argparse.REMAINDER)
    k = sub.add_parser("keys", help="make CURVE keys for central and the named modules")
    k.add_argument("dir", metavar="DIR", help="the key folder (made, mode 0700)")
    k.add_argument(
        "names",
        metavar="NAME",
        nargs="*",
        help="a key per name; a key NAME takes the module names NAME and NAME.* (e.g. c1 for "
        "c1.controller and c1.behaviors)",
    )
    d = sub.add_parser("demo", help="the wing-ladder assembly as 23 processes")
    RunOptions.add_arguments(d)
    u = sub.add_parser(
        "run", help="your own task tree (a .py file whose root task is main) against a world"
    )
    u.add_argument("tree", metavar="TREE.py", help="a Python file defining TDL tasks")
    u.add_argument("--task", default="main", help="the root task's name (default: main)")
    RunOptions.add_arguments(u)
    pl = sub.add_parser("plan", help="print the planning layer's plan (and a Gantt chart PNG)")
    pl.add_argument("--world", metavar="DIR", help="a world or site folder of your own")
    RunOptions.add_arguments(pl, only=("ladders",))
    pl.add_argument("--gantt", default="plan.png", metavar="FILE.png", help="the chart's file")
    pl.add_argument(
        "--budget",
        type=positive(float, "--budget"),
        default=2.0,
        help="CP-SAT's deterministic seconds to improve the greedy plan",
    )
    pl.add_argument(
        "--wall",
        type=positive(float, "--wall"),
        default=None,
        help="the most wall seconds CP-SAT searches, on every core (default 10)",
    )
    r = sub.add_parser("render", help="pictures of a recorded run: PNG, GIF, Gantt, paths")
    r.add_argument("recording", metavar="FILE.mcap")
    r.add_argument("--out", default="render", metavar="DIR", help="output folder")
    r.add_argument("--snapshots", type=positive(int, "--snapshots"), default=6)
    r.add_argument(
        "--every",
        type=positive(float, "--every"),
        default=5.0,
        help="simulated seconds between animation frames",
    )
    r.add_argument("--mp4", action="store_true", help="an MP4 instead of a GIF (needs ffmpeg)")
    p = sub.add_parser("replay", help="play a recorded run back into the viewer or onto the bus")
    p.add_argument("recording", metavar="FILE.mcap")
    p.add_argument(
        "--speed",
        type=positive(float, "--speed"),
        default=1.0,
        help="times simulated real time (default 1)",
    )
    p.add_argument("--publish", action="store_true", help="republish the messages on the bus")
    p.add_argument("--no-view", action="store_true", help="do not show it (with --publish)")
    p.add_argument("--headless", action="store_true", help="write frames, open no window")
    p.add_argument("--frames", default="syndicate-replay", metavar="DIR")
    p.add_argument("--central", default=None, help="the bus to publish on (with --publish)")
    rb = sub.add_parser(
        "realbot",
        help="a physical-robot stand-in (python -m simulator.realbot; --help for its options)",
        add_help=False,
    )
    rb.add_argument("args", nargs=argparse.REMAINDER)
    b = sub.add_parser("bus-demo", help="a short demo of the bus across processes")
    b.add_argument("--seconds", type=positive(float, "--seconds"), default=3.0)
    b.add_argument("--robots", type=positive(int, "--robots"), default=3)
    b.add_argument(
        "--pose-rate",
        type=positive(float, "--pose-rate"),
        default=20.0,
        help="pose messages per second per robot (Hz)",
    )
    b.add_argument("--report", metavar="FILE", help="also save the run report as JSON")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["realbot"]:  # its own options, its own parser
        from simulator.realbot import main as realbot_main

        return realbot_main(argv[1:])
    if argv[:1] == ["central"]:  # the same: every option of python -m ipc.central
        from ipc.central import main as central_main

        return central_main(argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == "keys":
        from ipc.auth import make_keys

        try:
            made = make_keys(args.dir, args.names)
        except (ValueError, OSError) as exc:
            print(f"syndicate keys: {exc}", file=sys.stderr)
            return 2
        for path in made:
            print(f"syndicate keys: made {path} (and its .key_secret)")
        print(f"syndicate keys: {len(made)} new key pair(s) in {args.dir}")
        return 0
    if args.command in ("demo", "run"):
        from pathlib import Path

        from syndicate.demo import run
        from syndicate.options import OptionError

        tree = f"{Path(args.tree).resolve()}:{args.task}" if args.command == "run" else ""
        try:
            options = RunOptions.from_args(args, tree=tree)
        except OptionError as exc:
            print(f"syndicate {args.command}: {exc}", file=sys.stderr)
            return 2
        return run(options)
    if args.command == "plan":
        from syndicate.planner.show import main as plan_main

        return plan_main(args.world or "", args.ladders, args.gantt, args.budget, wall=args.wall)
    if args.command == "render":
        from syndicate.view.render import main as render_main

        return render_main(args.recording, args.out, args.snapshots, args.every, args.mp4)
    if args.command == "replay":
        from syndicate.view.replay import main as replay_main

        return replay_main(args)
    if args.command == "bus-demo":
        from syndicate.busdemo import run_demo

        report = run_demo(args.seconds, args.robots, args.pose_rate)
        if args.report:
            with open(args.report, "w") as f:
                json.dump(report, f, indent=2)
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
