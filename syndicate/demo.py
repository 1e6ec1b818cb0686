"""``syndicate demo``: the wing-ladder assembly as 23 processes, with a progress display.

Starts central, the simulator, every robot's controller, behaviors and
executive, and the leader (:class:`syndicate.launcher.Stack`); shows each
step of the assembly as the leader reports it; prints the run report. A
process that dies is named and the run stops with exit code 1; Ctrl-C stops
every process within five seconds.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from typing import Any

from ipc.child import available_cpus
from simulator.model import DataError, load_kinds
from syndicate import usertree
from syndicate.hybrid import parse_roles
from syndicate.launcher import WHOLE, ChildDied, Stack, split_fleet
from syndicate.messages import Progress, Report
from syndicate.options import OptionError, RunOptions
from syndicate.precheck import check_world
from syndicate.site import load_site

# The demo's stand-ins run on a clock of their own, as hardware does: 1000 s ahead of the
# bus clock and 50 ppm fast (the rest is the stand-in's defaults: docs/hybrid.md).
STAND_IN = ("--clock-offset", "1000", "--clock-drift", "50", "--seed", "1")
# --real-kind: the stand-ins' drive (simulator.model.DRIVES) by the option's name ("": the
# kind's own).
REAL_DRIVES = {"omni": "", "diff-drive": "differential"}
# The roles planned for a differential base (--real-kind diff-drive), and why the others
# are not: their motions need a sideways one.
DIFFERENTIAL_ROLES = {
    "rib-catcher": "",
    "spar-carrier": "its carry in formation runs along the spar, sideways of its heading",
    "rib-carrier": "its insertion turns the rib about its front corner, off its axle line",
}

# The assembly's steps, as the progress display and the report name them.
STEPS = (
    "spar retrieval",
    "carrying in formation",
    "rib retrieval",
    "carrier shuffle",
    "post attachment",
    "rib insertion",
)


def run(options: RunOptions | None = None, out=sys.stdout, **changes: Any) -> int:
    """Run the demo (:class:`~syndicate.options.RunOptions` says how; ``changes``: fields
    of it, e.g. ``run(placement="one", seed=3)``); returns the exit code: 0 the assembly
    succeeded, 1 it failed (or collided), 2 the world or an option was refused.

    The world (``world``: a folder of the user's own, :func:`syndicate.world.load_world`)
    is validated and checked (:func:`syndicate.precheck.check_world`; ``check=False``
    skips the check) before any process starts; so are a user's tree (``tree``), the real
    robots' roles (``real``, docs/hybrid.md) and the breakdowns (``breakdowns``)."""
    try:
        opts = (options or RunOptions()).replace(**changes)
    except OptionError as exc:
        print(f"syndicate: {exc}", file=sys.stderr)
        return 2
    try:
        site = load_site(opts.world or None, opts.ladders or None)
    except (DataError, ValueError) as exc:
        print(f"syndicate: the world is refused: {exc}", file=sys.stderr)
        return 2
    planned = (len(site.cells) > 1) if opts.planner is None else opts.planner
    why = _refused(opts, site, planned)
    if why:
        print(why, file=sys.stderr)
        return 2
    t0 = time.monotonic()
    count = _process_count(opts, site, planned)
    print(
        f"syndicate: starting {count} processes ({opts.placement}, {opts.mode})...",
        file=out,
        flush=True,
    )
    got: list[dict] = []
    code, stack, cpu = _assemble(opts, site, planned, got, out, t0)
    if code is not None:
        return code
    data = got[0]
    data["processes"], data["seed"], data["cpu"] = count, opts.seed, cpu
    if opts.record and stack is not None:
        _judge_recording(data, stack.recording)
    if opts.report:  # the leader wrote it; the launcher adds what only it knows
        with open(opts.report, "w") as f:
            f.write(json.dumps(data, indent=2) + "\n")
    _print_report(data, opts.record, out)
    print(f"syndicate: done in {time.monotonic() - t0:.1f} s", file=out)
    return 0 if data["ok"] else 1


def _refused(opts: RunOptions, site: Any, planned: bool) -> str:
    """Why the run cannot start ("" if it can): its tree, its world's check, its roles."""
    if planned and opts.tree:
        return "syndicate: a user's tree runs without the planner"
    if opts.tree:
        try:
            usertree.root(opts.tree)  # it imports, and has its root: before anything starts
        except usertree.TreeError as exc:
            return f"syndicate: {exc}"
    if opts.check and not opts.tree:  # the check is the assembly's; a tree has its own
        problems = [p for cell in site.cells for p in check_world(cell, load_kinds())[1]]
        if planned:  # every role of every ladder staffed from the site's robots
            from syndicate.planner import make_problem
            from syndicate.planner.validity import unstaffed

            problems += [f"plan: {why}" for why in unstaffed(make_problem(site))]
        if problems:
            head = (
                f"syndicate: the world is refused: {len(problems)} problem(s) found before "
                "the run (nothing was started):"
            )
            return "\n".join([head, *(f"  {p}" for p in problems)])
    return _roles_refused(opts, site)


def _roles_refused(opts: RunOptions, site: Any) -> str:
    """Why the real robots' roles or the breakdowns cannot be taken ("" if they can)."""
    try:
        roles = parse_roles(list(opts.real), opts.real_from)
    except ValueError as exc:
        return f"syndicate: {exc}"
    names = {m.name for m in site.roster}
    for robot in opts.breakdowns:
        if robot not in names or opts.placement == "separate":
            return (
                f"syndicate: --break {robot}: needs a robot of the roster and --placement "
                "per-robot or one"
            )
    for robot in roles:
        if robot not in names:
            return f"syndicate: --real: no robot {robot!r} in the roster"
    kinds = {m.name: m.kind for m in site.roster}
    for robot in roles if opts.real_kind == "diff-drive" else ():
        why = DIFFERENTIAL_ROLES.get(kinds[robot], "its kind has no differential plans")
        if why:
            return f"syndicate: --real-kind diff-drive: {robot} cannot be played so: {why}"
    for role in roles.values():
        if role.from_step and role.from_step not in STEPS:
            return (
                f"syndicate: --real: {role.from_step!r} is not a step (one of: {', '.join(STEPS)})"
            )
    return ""


def _process_count(opts: RunOptions, site: Any, planned: bool) -> int:
    """The run's processes, central aside (the paper's 7 robots: 23, 9 or 1)."""
    n = len(site.roster)
    # The cores placement's processes, as the launcher shares the fleet (Stack.shares).
    sharing = [""] * (n - len(opts.breakdowns))
    shares = len([s for s in split_fleet(sharing, available_cpus()) if s])
    count = {"separate": 3 * n + 2, "per-robot": n + 2, "one": 1, "cores": shares}
    count = count[opts.placement] + len(opts.real)
    count += 1 if planned and opts.placement not in WHOLE else 0
    return count + (len(opts.breakdowns) if opts.placement in WHOLE else 0)  # each its own


def stack_of(opts: RunOptions, site: Any, planned: bool) -> Stack:
    """The stack of processes that runs ``opts`` on ``site`` (not launched yet)."""
    return Stack(
        site.scenario(pose_rate=opts.pose_rate, seed=opts.seed),
        mode=opts.mode,
        placement=opts.placement,
        executives=True,
        report=opts.report,
        client="launcher",
        record=opts.record,
        view=opts.view,
        view_args=opts.view_args() or (),
        world=opts.world,
        real=tuple(opts.real),
        real_from=opts.real_from,
        real_frame=opts.real_frame,
        real_drive=REAL_DRIVES[opts.real_kind],
        real_options=STAND_IN,
        tree=opts.tree,
        ladders=opts.ladders,
        planned=planned,
        planner_args=("--detail", opts.detail),
        breakdowns=opts.breakdowns,
        curve=opts.curve,
        central=opts.central,
        hosts=opts.hosts,
        control_fifo=opts.control_fifo,
        cpu=opts.cpu,
    )


def _assemble(
    opts: RunOptions, site: Any, planned: bool, got: list[dict], out: Any, t0: float
) -> tuple[int | None, Stack | None, Any]:
    """Launch the stack, show the progress until the report comes (into ``got``), stop it.
    Returns (an exit code if the run ended without a report, the stack, its CPU load)."""
    # SIGTERM is handled as Ctrl-C: every child stopped, the folder removed (exit 143).
    terminated: list[int] = []

    def on_term(signum: int, frame: object) -> None:
        terminated.append(signum)
        raise KeyboardInterrupt

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, on_term)
    stack: Stack | None = None
    try:
        with stack_of(opts, site, planned) as stack:
            return None, stack, _until_report(stack, opts, got, out, t0)
    except ChildDied as exc:
        print(f"syndicate: {exc}; stopped every process", file=sys.stderr)
        if stack is not None and stack.kept_logs is not None:
            print(f"syndicate: every process's log is kept in {stack.kept_logs}", file=sys.stderr)
        return 1, stack, None
    except _NoReport:
        print(f"syndicate: no report after {opts.timeout} s", file=sys.stderr)
        return 1, stack, None
    except KeyboardInterrupt:
        how = "terminated" if terminated else "interrupted"
        print(f"syndicate: {how}; stopped every process", file=sys.stderr)
        return (143 if terminated else 130), stack, None
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _NoReport(Exception):
    """The run sent no report within its timeout."""


def _until_report(stack: Stack, opts: RunOptions, got: list[dict], out: Any, t0: float) -> Any:
    """Show the progress of a launched stack until its report comes; its CPU load."""
    assert stack.bus is not None
    # Central is a child of its own, or inside the one-process system.
    started = len(stack.children) - (0 if stack.central_inside else 1)
    print(
        f"syndicate: {started} processes and central up in {time.monotonic() - t0:.1f} s; "
        "assembling",
        file=out,
        flush=True,
    )

    def show(m: Progress, env: object) -> None:
        mark = {"started": "..", "done": "ok", "failed": "!!"}.get(m.state, m.state)
        print(
            f"  [{m.sim_time:8.2f} s sim | {m.wall_time - t0:6.1f} s wall] {mark} "
            f"{m.step}: {m.detail}",
            file=out,
            flush=True,
        )

    stack.bus.subscribe(Progress, show)
    stack.bus.subscribe(Report, lambda m, env: got.append(json.loads(m.json)))
    stack.start()
    deadline = time.monotonic() + opts.timeout
    while not got:
        stack.bus.listen(0.1)
        stack.check(finish_grace=15.0)
        if time.monotonic() > deadline:
            raise _NoReport
    return stack.cpu_load()


def _print_report(data: dict, record: str, out: Any) -> None:
    """The run report's summary, its robots, collisions, ladders, re-plans, recording."""
    bulky = ("per_step", "robots", "collisions", "ladders", "plan", "utilization", "replans")
    summary = {k: v for k, v in data.items() if k not in bulky}
    print("run report:", json.dumps(summary, indent=2), file=out)
    for r in data["robots"]:
        if r["carrying"]:
            doing = f"holds {r['carrying']} at hold {r['hold']}"
        else:
            doing = "free" if r["free"] else "busy"
        print(f"  {r['name']:15} {r['workspace'] or '-':9} {doing}", file=out)
    for c in data.get("collisions", []):
        print(
            f"  collision: {c['a']} / {c['b']} at ({c['x_m']:.3f}, {c['y_m']:.3f}) m, "
            f"{c['sim_time_s']:.2f} s",
            file=out,
        )
    for station, lad in data.get("ladders", {}).items():
        state = "complete" if lad["complete"] else "NOT complete"
        print(
            f"  {station}: {state}, {lad['ribs_installed']} ribs, {lad['sim_seconds']:.1f} s, "
            f"{lad['shuffles']} shuffles",
            file=out,
        )
    for rp in data.get("replans", []):
        print(f"  re-planned at {rp['sim_time_s']:.1f} s: {rp['why']}", file=out)
    rec = data.get("recording")
    if rec and not rec["error"]:
        print(
            f"syndicate: recorded {rec['messages']} messages in {record} "
            f"(syndicate render {record})",
            file=out,
        )
    elif rec:
        print(f"syndicate: the recording {record} is not whole: {rec['error']}", file=sys.stderr)


def _judge_recording(data: dict, recording: dict) -> None:
    """Add what the recording holds to the report (``recording``: messages, dropped,
    complete, and ``coverage``, its span over the simulated span in lockstep, where its log
    times are simulated); one that lost anything, or is not complete, fails the run."""
    rec = dict(recording)
    if data.get("sim_seconds"):
        rec["coverage"] = round(rec.get("span_s", 0.0) / data["sim_seconds"], 6)
    data["recording"] = rec
    if rec.get("error") and data.get("ok"):
        data["ok"] = False
        data["error"] = f"the recording is not whole: {rec['error']}"
