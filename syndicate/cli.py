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


def _integer(name: str, low: int, high: int | None = None):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{name} must be >= {low}, got {text!r}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{name} must be <= {high}, got {text!r}")
        return value

    return parse


_seed = _integer("--seed", 0)
_fifo = _integer("--control-fifo", 0, 99)


def _cpu(text: str) -> str:
    from ipc.child import cpu_choice_argument  # here: the command line starts light

    return cpu_choice_argument(text)


def _frame(text: str) -> tuple[float, float, float]:
    from syndicate.hybrid import parse_frame

    try:
        return parse_frame(text)
    except ValueError as exc:
        raise SystemExit(f"syndicate: {exc}") from None


def _add_run_options(d: argparse.ArgumentParser) -> None:
    """The options of a run, the same for ``demo`` and ``run``."""
    d.add_argument(
        "--mode",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="the clock: lockstep (deterministic, fast) or realtime",
    )
    d.add_argument(
        "--placement",
        choices=("separate", "per-robot", "one"),
        default="separate",
        help="separate: the paper's 23 processes; per-robot: one process per robot; "
        "one: everything in one process",
    )
    d.add_argument(
        "--pose-rate",
        type=_positive(float, "--pose-rate"),
        default=50.0,
        help="realtime: poses per second (Hz)",
    )
    d.add_argument(
        "--seed",
        type=_seed,
        default=1,
        help="where the parts lie in the depot, off their slots by up to 3 mm and 0.2 deg "
        "(the same seed, the same run; default 1)",
    )
    d.add_argument("--report", metavar="FILE", help="also save the run report as JSON")
    d.add_argument(
        "--control-fifo",
        type=_fifo,
        default=0,
        metavar="PRIORITY",
        help="realtime: run a pose's path (central, the simulator, the controllers) under "
        "the real-time policy SCHED_FIFO at PRIORITY, 1-99, where permitted (root or "
        "CAP_SYS_NICE); default 0: not",
    )
    d.add_argument(
        "--cpu",
        type=_cpu,
        default="auto",
        metavar="CPU",
        help="the one-process placement's CPU: auto (default: in lockstep, bound to the CPU "
        "it starts on, about two fifths less time here), none (free), or a CPU's index "
        "(bound there, e.g. two runs side by side)",
    )
    d.add_argument(
        "--world",
        metavar="DIR",
        help="a world of your own: a folder with any of wing_ladder.json, factory.json, "
        "roster.json (a missing file is the default one)",
    )
    d.add_argument(
        "--real",
        action="append",
        default=[],
        metavar="ROBOT=REAL[@STEP]",
        help="play ROBOT's role with a physical-robot stand-in named REAL, from STEP on "
        "(default: --real-from); repeatable",
    )
    d.add_argument(
        "--real-from",
        default="",
        metavar="STEP",
        help='switch to the real robot at this step, e.g. "post attachment" (default: '
        "from the start)",
    )
    d.add_argument(
        "--real-frame",
        default="5,-3,30",
        metavar="X,Y,DEG",
        help="the stand-in's odometry frame in the station's (m, m, deg)",
    )
    d.add_argument(
        "--no-check",
        action="store_true",
        help="start even if the pre-run check finds that the world's layout cannot work",
    )
    d.add_argument(
        "--record", metavar="FILE.mcap", help="record all bus traffic in MCAP (Foxglove, mcap)"
    )
    d.add_argument("--view", action="store_true", help="open the live viewer")
    _add_site_options(d)
    d.add_argument(
        "--planner",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="the planning layer hands the leader the steps (default: on a site of several "
        "ladders); --no-planner: the leader runs each cell's own tree",
    )
    d.add_argument(
        "--break",
        dest="breakdowns",
        action="append",
        default=[],
        metavar="ROBOT@SECONDS",
        help="that robot breaks down at that simulated time (per-robot or one placement: "
        "the robot runs as a process of its own); the planner re-plans",
    )
    d.add_argument(
        "--detail",
        choices=("full", "partial", "minimal"),
        default="full",
        help="how much the planner names: every robot, only robots from other cells, none",
    )
    d.add_argument(
        "--view-frames",
        metavar="DIR",
        default="syndicate-view",
        help="where a viewer without a display writes its frames",
    )


def _breakdowns(specs: list[str]) -> dict[str, float]:
    out = {}
    for spec in specs:
        robot, _, t = spec.partition("@")
        try:
            out[robot] = float(t)
        except ValueError:
            raise SystemExit(f"syndicate demo: --break {spec!r}: expected ROBOT@SECONDS") from None
    return out


def _add_site_options(d: argparse.ArgumentParser) -> None:
    d.add_argument(
        "--central",
        metavar="ADDRESS",
        default="",
        help="central's address (default: a Unix socket in the run's folder); for other "
        "hosts, tcp://IP:PORT on an address they reach (with --curve)",
    )
    d.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="GROUP=PREFIX",
        dest="hosts",
        help="run a group of processes (central, system, robots) under a command prefix, "
        "e.g. robots='ip netns exec ns-robots' or robots='ssh robot1' (docs/reliability.md)",
    )
    d.add_argument(
        "--curve",
        action="store_true",
        help="CURVE on the bus: a key for every process, central lets in only those",
    )
    d.add_argument(
        "--ladders",
        type=_positive(int, "--ladders"),
        default=0,
        metavar="N",
        help="N copies of the world's ladder, each at a station of its own (a generated site)",
    )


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
    _add_run_options(d)
    u = sub.add_parser(
        "run", help="your own task tree (a .py file whose root task is main) against a world"
    )
    u.add_argument("tree", metavar="TREE.py", help="a Python file defining TDL tasks")
    u.add_argument("--task", default="main", help="the root task's name (default: main)")
    _add_run_options(u)
    pl = sub.add_parser("plan", help="print the planning layer's plan (and a Gantt chart PNG)")
    pl.add_argument("--world", metavar="DIR", help="a world or site folder of your own")
    _add_site_options(pl)
    pl.add_argument("--gantt", default="plan.png", metavar="FILE.png", help="the chart's file")
    pl.add_argument(
        "--budget",
        type=_positive(float, "--budget"),
        default=2.0,
        help="CP-SAT's deterministic seconds to improve the greedy plan",
    )
    pl.add_argument(
        "--wall",
        type=_positive(float, "--wall"),
        default=None,
        help="the most wall seconds CP-SAT searches, on every core (default 10)",
    )
    r = sub.add_parser("render", help="pictures of a recorded run: PNG, GIF, Gantt, paths")
    r.add_argument("recording", metavar="FILE.mcap")
    r.add_argument("--out", default="render", metavar="DIR", help="output folder")
    r.add_argument("--snapshots", type=_positive(int, "--snapshots"), default=6)
    r.add_argument(
        "--every",
        type=_positive(float, "--every"),
        default=5.0,
        help="simulated seconds between animation frames",
    )
    r.add_argument("--mp4", action="store_true", help="an MP4 instead of a GIF (needs ffmpeg)")
    p = sub.add_parser("replay", help="play a recorded run back into the viewer or onto the bus")
    p.add_argument("recording", metavar="FILE.mcap")
    p.add_argument(
        "--speed",
        type=_positive(float, "--speed"),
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
    b.add_argument("--seconds", type=_positive(float, "--seconds"), default=3.0)
    b.add_argument("--robots", type=_positive(int, "--robots"), default=3)
    b.add_argument(
        "--pose-rate",
        type=_positive(float, "--pose-rate"),
        default=20.0,
        help="pose messages per second per robot (Hz)",
    )
    b.add_argument("--report", metavar="FILE", help="also save the run report as JSON")
    return parser


def _hosts(specs: list[str]) -> dict[str, tuple[str, ...]]:
    """``GROUP=PREFIX`` options as {group: the prefix's words}."""
    import shlex

    hosts = {}
    for spec in specs:
        group, eq, prefix = spec.partition("=")
        if not eq or not prefix.strip():
            raise SystemExit(f"syndicate: --host: expected GROUP=PREFIX, got {spec!r}")
        hosts[group] = tuple(shlex.split(prefix))
    return hosts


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

        report = str(Path(args.report).resolve()) if args.report else ""
        record = str(Path(args.record).resolve()) if args.record else ""
        if record and not record.endswith(".mcap"):
            print(f"syndicate demo: --record: {args.record!r} must end in .mcap", file=sys.stderr)
            return 2
        view = ("--frames", str(Path(args.view_frames).resolve())) if args.view else None
        return run(
            args.mode,
            args.placement,
            args.pose_rate,
            report,
            seed=args.seed,
            record=record,
            view=view,
            world=str(Path(args.world).resolve()) if args.world else "",
            check=not args.no_check,
            real=tuple(args.real),
            real_from=args.real_from,
            real_frame=_frame(args.real_frame),
            tree=f"{Path(args.tree).resolve()}:{args.task}" if args.command == "run" else "",
            ladders=args.ladders,
            planner=args.planner,
            detail=args.detail,
            breakdowns=_breakdowns(args.breakdowns),
            curve=args.curve,
            central=args.central,
            hosts=_hosts(args.hosts),
            control_fifo=args.control_fifo,
            cpu=args.cpu,
        )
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
