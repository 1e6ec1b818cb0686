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

from simulator.model import DataError, load_kinds
from syndicate import usertree
from syndicate.hybrid import parse_roles
from syndicate.launcher import ChildDied, Stack
from syndicate.messages import Progress, Report
from syndicate.precheck import check_world
from syndicate.site import load_site

# The demo's stand-ins run on a clock of their own, as hardware does: 1000 s ahead of the
# bus clock and 50 ppm fast (the rest is the stand-in's defaults: docs/hybrid.md).
STAND_IN = ("--clock-offset", "1000", "--clock-drift", "50", "--seed", "1")

# The assembly's steps, as the progress display and the report name them.
STEPS = (
    "spar retrieval",
    "carrying in formation",
    "rib retrieval",
    "carrier shuffle",
    "post attachment",
    "rib insertion",
)


def run(
    mode: str = "lockstep",
    placement: str = "separate",
    pose_rate: float = 50.0,
    report: str = "",
    timeout: float = 1800.0,
    out=sys.stdout,
    seed: int | None = 1,
    record: str = "",
    view: tuple[str, ...] | None = None,
    world: str = "",
    check: bool = True,
    real: tuple[str, ...] = (),
    real_from: str = "",
    real_frame: tuple[float, float, float] = (5.0, -3.0, 30.0),
    tree: str = "",
    ladders: int = 0,
    planner: bool | None = None,
    detail: str = "full",
    breakdowns: dict[str, float] | None = None,
    curve: bool = False,
    central: str = "",
    hosts: dict[str, tuple[str, ...]] | None = None,
    control_fifo: int = 0,
    cpu: str = "auto",
) -> int:
    """Run the demo; returns the exit code (0: the assembly succeeded). ``seed``: where the
    parts lie in the depot (see :meth:`syndicate.world.World.scenario`; None: exactly on
    their slots). ``record``: an MCAP file for all bus traffic; ``view``: start the live
    viewer (with these arguments). ``world``: a world folder of the user's own
    (:func:`syndicate.world.load_world`), validated and checked
    (:func:`syndicate.precheck.check_world`; ``check=False`` skips the check) before any
    process starts. ``real``: ``ROBOT=REAL`` roles played by a physical-robot stand-in from
    the step ``real_from`` on (empty: from the start), its odometry frame at ``real_frame``
    (x m, y m, deg) in the station's (see docs/hybrid.md). ``tree``: a user's own task
    tree, ``FILE.py[:TASK]`` (:mod:`syndicate.usertree`), run instead of the assembly
    (``syndicate run``). ``ladders``: the world's ladder copied N times, each at a
    station of its own (:mod:`syndicate.site`); ``planner``: the planning layer hands the
    leader the steps, naming robots to ``detail`` (None: on a site of several ladders).
    ``breakdowns``: robot -> the simulated second it breaks down (``per-robot`` placement).
    ``curve``: CURVE on the bus, a key for every process (:mod:`ipc.auth`). ``central``:
    central's address; ``hosts``: group (central, system, robots) -> a command prefix that
    runs its processes on another host or network namespace. ``control_fifo``: realtime, a
    pose's path under SCHED_FIFO at this priority, where permitted (0: not; see
    :class:`syndicate.launcher.Stack`). ``cpu``: where the one-process placement runs
    (``auto``: in lockstep, bound to the CPU it starts on; ``none``; a CPU's index).
    Exit codes: 0 the assembly succeeded, 1 it failed (or collided), 2 the world
    was refused."""
    try:
        site = load_site(world or None, ladders or None)
    except (DataError, ValueError) as exc:
        print(f"syndicate: the world is refused: {exc}", file=sys.stderr)
        return 2
    planned = (len(site.cells) > 1) if planner is None else planner
    if planned and tree:
        print("syndicate: a user's tree runs without the planner", file=sys.stderr)
        return 2
    if tree:
        try:
            usertree.root(tree)  # it imports, and has its root: before anything starts
        except usertree.TreeError as exc:
            print(f"syndicate: {exc}", file=sys.stderr)
            return 2
    if check and not tree:  # the check is the assembly's; a user's tree has its own needs
        problems = [p for cell in site.cells for p in check_world(cell, load_kinds())[1]]
        if planned:  # every role of every ladder staffed from the site's robots
            from syndicate.planner import make_problem
            from syndicate.planner.validity import unstaffed

            problems += [f"plan: {why}" for why in unstaffed(make_problem(site))]
        if problems:
            print(
                f"syndicate: the world is refused: {len(problems)} problem(s) found "
                "before the run (nothing was started):",
                file=sys.stderr,
            )
            for p in problems:
                print(f"  {p}", file=sys.stderr)
            return 2
    t0 = time.monotonic()
    n = len(site.roster)  # the paper's 7 robots: 23, 9 or 1 processes (central aside)
    count = {"separate": 3 * n + 2, "per-robot": n + 2, "one": 1}[placement] + len(real)
    count += 1 if planned and placement != "one" else 0
    count += len(breakdowns or {}) if placement == "one" else 0  # each in a process of its own
    try:
        roles = parse_roles(list(real), real_from)
    except ValueError as exc:
        print(f"syndicate: {exc}", file=sys.stderr)
        return 2
    names = {m.name for m in site.roster}
    for robot in breakdowns or {}:
        if robot not in names or placement == "separate":
            print(
                f"syndicate: --break {robot}: needs a robot of the roster and --placement "
                "per-robot or one",
                file=sys.stderr,
            )
            return 2
    for robot in roles:
        if robot not in names:
            print(f"syndicate: --real: no robot {robot!r} in the roster", file=sys.stderr)
            return 2
    for role in roles.values():
        if role.from_step and role.from_step not in STEPS:
            print(
                f"syndicate: --real: {role.from_step!r} is not a step (one of: {', '.join(STEPS)})",
                file=sys.stderr,
            )
            return 2
    # SIGTERM is handled as Ctrl-C: every child stopped, the folder removed (exit 143).
    terminated: list[int] = []

    def on_term(signum: int, frame: object) -> None:
        terminated.append(signum)
        raise KeyboardInterrupt

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, on_term)
    print(f"syndicate: starting {count} processes ({placement}, {mode})...", file=out, flush=True)
    got: list[dict] = []
    stack: Stack | None = None
    try:
        with Stack(
            site.scenario(pose_rate=pose_rate, seed=seed),
            mode=mode,
            placement=placement,
            executives=True,
            report=report,
            client="launcher",
            record=record,
            view=view is not None,
            view_args=view or (),
            world=world,
            real=tuple(real),
            real_from=real_from,
            real_frame=real_frame,
            real_options=STAND_IN,
            tree=tree,
            ladders=ladders,
            planned=planned,
            planner_args=("--detail", detail),
            breakdowns=breakdowns,
            curve=curve,
            central=central,
            hosts=hosts,
            control_fifo=control_fifo,
            cpu=cpu,
        ) as stack:
            assert stack.bus is not None
            # Central is a child of its own, or inside the one-process system.
            started = len(stack.children) - (0 if stack.central_inside else 1)
            print(
                f"syndicate: {started} processes and central up in "
                f"{time.monotonic() - t0:.1f} s; assembling",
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
            deadline = time.monotonic() + timeout
            while not got:
                stack.bus.listen(0.1)
                stack.check(finish_grace=15.0)
                if time.monotonic() > deadline:
                    print(f"syndicate: no report after {timeout} s", file=sys.stderr)
                    return 1
            cpu = stack.cpu_load()
    except ChildDied as exc:
        print(f"syndicate: {exc}; stopped every process", file=sys.stderr)
        if stack is not None and stack.kept_logs is not None:
            print(f"syndicate: every process's log is kept in {stack.kept_logs}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        how = "terminated" if terminated else "interrupted"
        print(f"syndicate: {how}; stopped every process", file=sys.stderr)
        return 143 if terminated else 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    data = got[0]
    data["processes"] = count
    data["seed"] = seed
    data["cpu"] = cpu
    if record and stack is not None:
        _judge_recording(data, stack.recording)
    if report:  # the leader wrote it; the launcher adds what only it knows
        with open(report, "w") as f:
            f.write(json.dumps(data, indent=2) + "\n")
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
    print(f"syndicate: done in {time.monotonic() - t0:.1f} s", file=out)
    return 0 if data["ok"] else 1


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
