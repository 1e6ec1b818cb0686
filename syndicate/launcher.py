"""The launcher: starts the bus, the simulator and each robot's processes, and supervises them.

Placement is configuration: ``separate`` (a controller process and a
behaviors process per robot, the paper's layout), ``per-robot`` (one process
per robot), ``one`` (every robot's components in one process; in lockstep central
too, :attr:`Stack.central_inside`). The caller is
one more module on the bus (``client``), with a TDL executive on the
simulation's clock; the simulator starts stepping once every component and
the caller are ready (:meth:`Stack.start`), so lockstep runs are
deterministic.

Supervision: a child that exits while the stack runs is named in a
:class:`ChildDied` error. Shutdown (also on error or Ctrl-C) stops every
child within five seconds (terminate, then kill) and removes the sockets.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import ipc
from behaviors.messages import Goal
from ipc.child import (
    available_cpus,
    check_cpu_choice,
    child_setup,
    cpu_seconds_of,
    fifo_of,
    nice_of,
    raise_to_fifo,
)
from ipc.mcap import summarize
from simulator import messages as S
from simulator.process import wait_ready
from syndicate.cpu import CpuTimes, cpu_load, cpu_times
from syndicate.taskevents import TASK_EVENTS_ENV
from syndicate.usertree import TREE_ENV
from tdl import Executive

# In realtime, the deliberative processes run this much nicer than the control loop
# (central, the simulator, the controllers, the behaviors, the stand-ins): on a loaded
# machine the scheduler serves a pose or a twist before a task tree's next step. Any
# user may lower a process's priority; none but root may raise it, hence this way round.
# In lockstep every process waits on the barrier anyway: all run at the same priority.
DELIBERATIVE_NICE = 5
PLACEMENTS = ("separate", "per-robot", "one", "cores")
# The placements whose system (central inside, the simulator, the leader, the planner and
# robots) is one process: syndicate.allinone.
WHOLE = ("one", "cores")
# The system's share of the fleet in "cores", against another process's (it runs the
# simulator, central, the leader and the planner besides).
# (At 10 ladders, 0.5: rtf 0.82; 0.25: 0.54; 1.0: 0.75.)
SYSTEM_SHARE = 0.5
READY_BASE_S = 30.0  # s: a start's allowance, and half a second per process
WORKING_CPU = 0.2  # of a core: processes using this much while starting are working
STALL_S = 10.0  # s: processes not ready that use no CPU for this long are stuck
READY_LIMIT_S = 600.0  # s: the longest a start may take, however busy
# Where the system's message types are declared: imported by a recording central.
MESSAGE_MODULES = "simulator.messages,behaviors.messages,tdl.messages,syndicate.messages"
MODES = ("lockstep", "realtime")


class ChildDied(RuntimeError):
    """A process of the stack exited while the stack was running."""

    def __init__(self, name: str, code: int, stderr: str) -> None:
        self.name, self.code = name, code
        tail = stderr.strip().splitlines()[-5:]
        super().__init__(
            f"process {name!r} exited with code {code}" + (": " + " | ".join(tail) if tail else "")
        )


class Stack:
    """Central, the simulator and the robots' components, as child processes.

    Args:
        scenario: a scenario document (dict) or the path of a scenario file.
        mode: ``lockstep`` or ``realtime``.
        placement: see the module docstring.
        client: the caller's module name on the bus.
        quiet_timeout: lockstep: wall seconds a step may take before the
            processes holding it up are named.
        behaviors: start each robot's behaviors process (False: controllers only,
            ``separate`` placement; for benchmarks that drive controllers directly).
        executives: also start each robot's executive and the leader, which runs
            the assembly (the faithful layout: 23 processes with the simulator).
        leader: with ``executives``, start the leader too (False: only the robots'
            executives, for a caller that spawns tasks on them itself).
        report: where the leader writes the run report (JSON).
        record: record every message to this file (MCAP if it ends in ``.mcap``,
            see :mod:`ipc.mcap`); the executives then publish their task events.
        view: also start the viewer (``syndicate.view.live``), which the run waits
            for; ``view_args`` are passed to it.
        world: the leader's world folder (:func:`syndicate.world.load_world`); the
            scenario must be that world's.
        real: ``ROBOT=REAL`` roles played by a physical-robot stand-in (one process
            each, ``simulator.realbot``, started where the robot starts, with its
            odometry frame at ``real_frame`` (x m, y m, deg) and ``real_options``
            passed on); the leader switches each from ``real_from`` (a step's name;
            empty: from the start). ``real_drive``: their bases' drive
            (:data:`simulator.model.DRIVES`; "": their kinds' own), which the leader
            plans their roles for.
        tree: a user's task tree, ``FILE.py[:TASK]``: the leader runs it instead of the
            assembly, and every process imports it (:mod:`syndicate.usertree`).
        ladders: the world's ladder copied N times, a cell each (:mod:`syndicate.site`).
        planned: also start the planner (``python -m syndicate.planner``), which hands
            the leader the steps (``planner_args`` passed on).
        breakdowns: robot -> simulated second at which it breaks down (its process leaves
            the bus and exits; ``per-robot`` placement): an expected exit, not a death.
        control_nice: realtime: the nice value of a pose's path (:meth:`on_pose_path`:
            central, the simulator, the controllers, the stand-ins). 0, the default,
            runs them as other programs; below 0 raises them above, which needs root or
            CAP_SYS_NICE (without, they run at 0). On this machine a raise to -5 did
            not shorten the demo's pose-age tail under load (docs/performance.md,
            "Issue #16, 2026-12-21"); it is there for a robot's computer whose control
            loop shares its cores with heavier programs.
        control_fifo: realtime: the pose's path under the real-time policy SCHED_FIFO at
            this priority (1 to 99; 0, the default: not), from :meth:`start` on (every
            process started, imported and ready at its ordinary priority first; not those
            run on another host). It then runs ahead of every ordinary process whenever a
            pose is on its way; it needs root or CAP_SYS_NICE, and a container may forbid
            it (then it runs as without).
            What it bought on this machine: docs/performance.md ("Issue #16,
            2026-12-21 (later)").
        cpu: where the one-process system runs (``syndicate.allinone --cpu``): ``auto``,
            the default, binds it in lockstep to the CPU it starts on, its threads with
            it, which took about two fifths off a run here; ``none`` leaves it free;
            a CPU's index binds it there in either mode (two runs side by side, each on a
            core of its own). The other placements' processes are never bound.
    """

    def __init__(
        self,
        scenario: dict | str | Path,
        *,
        mode: str = "lockstep",
        placement: str = "separate",
        client: str = "client",
        quiet_timeout: float = 10.0,
        behaviors: bool = True,
        executives: bool = False,
        leader: bool = True,
        report: str = "",
        record: str = "",
        view: bool = False,
        view_args: tuple[str, ...] = (),
        world: str = "",
        real: tuple[str, ...] = (),
        real_from: str = "",
        real_frame: tuple[float, float, float] = (0.0, 0.0, 0.0),
        real_drive: str = "",
        real_options: tuple[str, ...] = (),
        tree: str = "",
        ladders: int = 0,
        planned: bool = False,
        planner_args: tuple[str, ...] = (),
        breakdowns: dict[str, float] | None = None,
        curve: bool = False,
        central: str = "",
        hosts: dict[str, tuple[str, ...]] | None = None,
        control_nice: int = 0,
        control_fifo: int = 0,
        cpu: str = "auto",
        cores: int = 0,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        if placement not in PLACEMENTS:
            raise ValueError(
                f"placement: expected one of {', '.join(PLACEMENTS)}, got {placement!r}"
            )
        if not behaviors and placement != "separate":
            raise ValueError("behaviors=False needs the 'separate' placement")
        if executives and not leader and placement in WHOLE:
            raise ValueError("leader=False needs the 'separate' or 'per-robot' placement")
        if placement == "cores" and not executives:
            raise ValueError("the 'cores' placement is of the whole system (executives=True)")
        self.mode, self.placement, self.client = mode, placement, client
        if not 0 <= control_fifo <= 99:
            raise ValueError(
                f"control_fifo: a SCHED_FIFO priority, 1 to 99 (0: off), got {control_fifo}"
            )
        self.control_nice, self.control_fifo = control_nice, control_fifo
        self.cpu = check_cpu_choice(cpu)
        if cores < 0:
            raise ValueError(f"cores: the processes of the 'cores' placement, got {cores}")
        self.cores = cores or available_cpus()
        self.with_behaviors = behaviors
        self.with_executives = executives
        self.with_leader = executives and leader
        self.report_file = report
        self.world_dir = str(Path(world).resolve()) if world else ""
        self.record_file = record
        self.with_viewer = view
        self.view_args = view_args
        self.quiet_timeout = quiet_timeout
        self.dir = Path(tempfile.mkdtemp(prefix="syn-"))
        if isinstance(scenario, dict):
            self.scenario_file = self.dir / "scenario.json"
            self.scenario_file.write_text(json.dumps(scenario))
            doc = scenario
        else:
            self.scenario_file = Path(scenario)
            doc = json.loads(self.scenario_file.read_text())
        self.robots = [r["name"] for r in doc["robots"]]
        self.homes = {r["name"]: r["pose"] for r in doc["robots"]}
        self.kinds = {r["name"]: r["kind"] for r in doc["robots"]}
        # ROBOT=REAL or ROBOT=REAL@STEP (the leader reads the step).
        self.real_specs = tuple(real)
        self.real = {r: v.partition("@")[0] for r, v in (s.partition("=")[::2] for s in real)}
        unknown = [r for r in self.real if r not in self.homes]
        if unknown:
            raise ValueError(f"real: no robot {unknown[0]!r} in the scenario")
        self.real_from, self.real_frame, self.real_options = real_from, real_frame, real_options
        self.real_drive = real_drive
        self.tree = tree
        self.ladders, self.planned, self.planner_args = (
            ladders,
            planned and executives,
            planner_args,
        )
        self.breakdowns = dict(breakdowns or {})
        if self.breakdowns and placement == "separate":
            raise ValueError(
                "breakdowns need the 'per-robot' or 'one' placement (a robot that breaks down "
                "is a process of its own: in 'one', it alone)"
            )
        for r in self.breakdowns:
            if r not in self.homes:
                raise ValueError(f"breakdowns: no robot {r!r} in the scenario")
        self.address = central or f"ipc://{self.dir}/central"
        self.hosts = dict(hosts or {})
        unknown_groups = sorted(set(self.hosts) - set(HOST_GROUPS))
        if unknown_groups:
            raise ValueError(
                f"hosts: unknown group(s) {unknown_groups} (expected {', '.join(HOST_GROUPS)})"
            )
        self.keys: Path | None = self.dir / "keys" if curve else None
        self.central_restarts = 0
        self.children: dict[str, subprocess.Popen] = {}
        self.bus: ipc.Module | None = None
        self.executive: Executive | None = None
        self._started = False
        self._cpu_at_start: CpuTimes | None = None
        self._finished: dict[str, float] = {}  # child -> when it exited 0 (monotonic s)
        self.failed = False  # a child died: its logs are kept at close (kept_logs)
        # With ``record``, after close: what the recording holds (recording_outcome).
        self.recording: dict[str, Any] = {}
        self.kept_logs: Path | None = None

    # ----------------------------------------------------------- processes

    def host_group(self, name: str) -> str:
        """Which of :data:`HOST_GROUPS` a child belongs to: central, a robot's processes
        (its executive, controller, behaviours), or the rest of the system."""
        if name == "central":
            return "central"
        return "robots" if name.split(".")[0] in self.homes else "system"

    def on_pose_path(self, name: str) -> bool:
        """Whether the child ``name`` is on a pose's way from the simulator (or a
        physical robot's stand-in) to a controller: central, the simulator, a controller,
        a stand-in."""
        return (
            name in ("central", "simulator")
            or name.endswith(".controller")
            or name in self.real.values()
        )

    def nice_of(self, name: str) -> int | None:
        """The nice value the child ``name`` runs at (Linux's /proc), or None."""
        proc = self.children.get(name)
        return nice_of(proc.pid) if proc else None

    def fifo_of(self, name: str) -> int | None:
        """The SCHED_FIFO priority the child ``name`` runs at (0: none), or None."""
        proc = self.children.get(name)
        return fifo_of(proc.pid) if proc else None

    def _spawn(self, name: str, *args: str) -> subprocess.Popen:
        # Output to a log file per child: a pipe nobody reads would block a chatty child.
        ours = {ipc.ENV_VAR: self.address}
        if self.keys is not None:
            ours[ipc.KEYS_ENV] = str(self.keys)
        if self.tree:
            ours[TREE_ENV] = self.tree
        if self.record_file or self.with_viewer:
            ours[TASK_EVENTS_ENV] = "1"
        command = [sys.executable, *args]
        prefix = self.hosts.get(self.host_group(name))
        if prefix:
            # Another host (or network namespace): what it needs of our environment goes
            # on the command line, since a prefix such as ssh passes none of it.
            command = [*prefix, "env", *(f"{k}={v}" for k, v in ours.items()), *command]
        nice = 0
        if self.mode == "realtime":
            if deliberative(name):
                nice = DELIBERATIVE_NICE
            elif self.on_pose_path(name):
                nice = self.control_nice
        with (self.dir / f"{name}.log").open("w") as log:
            proc = subprocess.Popen(
                command,
                env={**os.environ, **ours},
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                text=True,
                preexec_fn=functools.partial(child_setup, nice),
            )
        self.children[name] = proc
        return proc

    def log(self, name: str) -> str:
        """What a child has printed so far."""
        try:
            return (self.dir / f"{name}.log").read_text()
        except OSError:
            return ""

    @property
    def components(self) -> list[str]:
        parts = ("controller", "behaviors") if self.with_behaviors else ("controller",)
        names = [f"{n}.{part}" for n in self.robots for part in parts]
        if self.with_executives:
            names += [*self.robots, *(["leader"] if self.with_leader else [])]
            names += ["planner"] if self.planned else []
        if self.with_viewer:
            names.append("viewer")
        return names + list(self.real.values())

    def permissions(self) -> ipc.Permissions:
        """Who may send what in this system: only controllers command the robots' wheels,
        only the leader and this stack's own client stop the simulator, and the simulator
        alone keeps the clock."""
        return ipc.Permissions(
            publish={
                ipc.spec_of(S.VelocityCommand).name: ("*.controller",),
                ipc.spec_of(S.StopRequest).name: ("leader", self.client),
                ipc.spec_of(S.Poses).name: ("simulator",),
                ipc.spec_of(S.OwnPose).name: ("simulator",),
                # A real robot's twists: from its twin in the simulator while it tracks,
                # and from the task that brings it to its start (the leader's, or this
                # stack's own client's: syndicate.hybrid.bring_real_to).
                ipc.spec_of(S.RealTwist).name: ("simulator", "leader", self.client),
            },
            clock="simulator",
            # A command is for one robot: only that robot's own part may send it.
            subjects={
                ipc.spec_of(S.VelocityCommand).name: _subject(S.VelocityCommand, "{}.controller"),
                ipc.spec_of(Goal).name: _subject(Goal, "{}.behaviors", "{}.executive"),
                ipc.spec_of(S.RealOdometry).name: _subject(S.RealOdometry, "{}"),
            },
        )

    @property
    def central_inside(self) -> bool:
        """Whether central runs inside the one-process system (``syndicate.allinone
        --central-here``) rather than as a process of its own: in lockstep, with the
        executives, no CURVE and no other hosts. A step's chain then crosses central over
        inproc, without a process's wake-up (docs/performance.md); in realtime central
        stays apart, so that routing a pose never waits for the GIL of the process it is
        routed to, and its restart policy holds."""
        return (
            self.placement in WHOLE
            and self.with_executives
            and self.mode == "lockstep"
            and self.keys is None
            and not self.hosts
        )

    def _central_options(self, record: str) -> list[str]:
        """Central's options for this system (``python -m ipc.central``'s)."""
        permissions = self.permissions().save(self.dir / "permissions.json")
        return [
            "--permissions",
            str(permissions),
            *(["--keys", str(self.keys)] if self.keys is not None else []),
            *(["--record", record, "--types", MESSAGE_MODULES] if record else []),
            # Each robot's own pose is its entry of the step's poses: recorded there.
            *(["--unrecorded", ipc.spec_of(S.OwnPose).name] if record else []),
            *(self._mcap_options() if record.endswith(".mcap") else []),
        ]

    def _start_central(self, record: str) -> None:
        self._spawn(
            "central",
            "-m",
            "ipc.central",
            "--address",
            self.address,
            *self._central_options(record),
        )
        self._await_central("central")

    def _await_central(self, name: str, timeout: float = 10.0) -> None:
        """Wait until the child ``name`` says its central listens (the one-process system
        imports the whole stack first: it is given longer, as the ready check is)."""
        proc = self.children[name]
        deadline = time.monotonic() + timeout
        while "central: listening" not in self.log(name):
            if proc.poll() is not None:
                raise ChildDied(name, proc.poll(), self.log(name))
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"process {name!r}: its central not listening after {timeout:.0f} s"
                )
            time.sleep(0.01)

    def _mcap_options(self) -> list[str]:
        """An MCAP recording carries Foxglove's well-known schemas, and in lockstep its log
        times are the simulated time (a 720 s assembly reads as 720 s)."""
        return [
            "--annotate",
            "syndicate.view.foxglove:FoxgloveAnnotator",
            "--log-time",
            "sim" if self.mode == "lockstep" else "wall",
        ]

    def _restart_central(self, code: int) -> None:
        """The restart policy: in realtime, a central that dies is started again on the
        same address (at most CENTRAL_RESTARTS times a run); every module notices the
        loss within a second and rejoins it (docs/reliability.md)."""
        self.central_restarts += 1
        old = self.dir / "central.log"
        old.rename(self.dir / f"central.{self.central_restarts}.log")
        record = self.record_file
        if record:  # a recording of its own: the first is kept, readable to its last chunk
            stem = record[: -len(".mcap")] if record.endswith(".mcap") else record
            record = f"{stem}.{self.central_restarts}.mcap"
        print(
            f"syndicate: central died (exit {code}); restarting it "
            f"({self.central_restarts} of {CENTRAL_RESTARTS})"
            + (f", recording to {record}" if record else ""),
            file=sys.stderr,
            flush=True,
        )
        self._start_central(record)

    def key_names(self) -> list[str]:
        """The keys of a run with CURVE: one per robot (for its controller, behaviors and
        executive), one per other process, one for this stack's client."""
        names = [*self.components, self.client, "simulator", "leader", "planner"]
        return sorted({n.split(".")[0] for n in names})

    def launch(self) -> Stack:
        """Start every process and wait until each is ready (not yet stepping)."""
        try:
            if self.keys is not None:
                ipc.make_keys(self.keys, self.key_names())
            sc, mode = str(self.scenario_file), ["--mode", self.mode]
            if self.central_inside:  # first: the others connect to it
                self._spawn_system(*self._central_options(self.record_file), "--central-here")
                self._await_central("system", timeout=60.0)
            else:
                self._start_central(self.record_file)
            self._spawn_stand_ins()
            if self.with_viewer:
                self._spawn("viewer", "-m", "syndicate.view.live", *self.view_args)
            if self.placement == "separate":
                for n in self.robots:
                    self._spawn(
                        f"{n}.controller",
                        "-m",
                        "behaviors.layer",
                        "--scenario",
                        sc,
                        "--robot",
                        n,
                        "--part",
                        "controller",
                        *mode,
                    )
                    if self.with_behaviors:
                        self._spawn(
                            f"{n}.behaviors",
                            "-m",
                            "behaviors.layer",
                            "--scenario",
                            sc,
                            "--robot",
                            n,
                            "--part",
                            "behaviors",
                            *mode,
                        )
            elif self.placement == "per-robot":
                # With executives, a robot's executive joins its process too.
                runner = "syndicate.robot" if self.with_executives else "behaviors.layer"
                for n in self.robots:
                    fault = ["--break-at", str(self.breakdowns[n])] if n in self.breakdowns else []
                    self._spawn(n, "-m", runner, "--scenario", sc, "--robot", n, *mode, *fault)
            elif self.with_executives:  # "one" and "cores": the system in one process
                # "cores": the other shares of the fleet, a process a core (syndicate.robot).
                for i, share in enumerate(self.shares[1:], 1):
                    if not share:  # more CPUs than robots
                        continue
                    robots = [a for n in share for a in ("--robot", n)]
                    cpu = ["--cpu", self._share_cpu(i)]
                    runner = ["-m", "syndicate.robot", "--scenario", sc]
                    self._spawn(f"robots-{i}", *runner, *robots, *mode, *cpu)
                # A robot that breaks down is a process of its own, so that it can leave.
                for n in sorted(self.breakdowns):
                    at = ["--break-at", str(self.breakdowns[n])]
                    robot = ["--scenario", sc, "--robot", n]
                    self._spawn(n, "-m", "syndicate.robot", *robot, *mode, *at)
                if not self.central_inside:
                    self._spawn_system()
            else:
                robots = [a for n in self.robots for a in ("--robot", n)]
                self._spawn("robots", "-m", "behaviors.layer", "--scenario", sc, *robots, *mode)
            whole = self.with_executives and self.placement in WHOLE
            if self.with_executives and not whole:
                if self.placement == "separate":
                    for n in self.robots:
                        self._spawn(f"{n}.executive", "-m", "syndicate.agent", "--robot", n, *mode)
                if self.with_leader:
                    extra = self._leader_args()
                    self._spawn("leader", "-m", "syndicate.leader", *mode, *extra)
                if self.planned:
                    self._spawn(
                        "planner",
                        "-m",
                        "syndicate.planner",
                        *mode,
                        *self._site_args(),
                        *self.planner_args,
                    )
            if not whole:
                self._spawn(
                    "simulator",
                    "-m",
                    "simulator",
                    "--scenario",
                    sc,
                    *mode,
                    "--wait-for",
                    ",".join([*self.components, self.client]),
                    "--quiet-timeout",
                    str(self.quiet_timeout),
                )
            clock = ipc.lockstep_clock(self.mode == "lockstep")
            self.bus = ipc.Module(self.client, self.address, clock=clock, keys=self.keys)
            self.executive = Executive(self.bus)
            # The wait grows with the processes to start (each imports the stack), and
            # goes on while they work: a leader laying out a large world on a slow or
            # busy machine is not stuck (a 30 s limit alone failed long-spars in a slow
            # hour, its layout then taking 20 s). It ends STALL_S after they stop using
            # CPU, or at READY_LIMIT_S whatever they do.
            names = {*self.components, "simulator"}
            t0 = time.monotonic()
            allowed = READY_BASE_S + 0.5 * len(self.children)
            ready: set[str] = set()
            used, working = self._children_cpu(), t0
            looked = t0
            while not names <= ready:
                self.check()
                try:
                    ready |= wait_ready(self.bus, names - ready, timeout=1.0, answered=ready)
                except TimeoutError:
                    now = time.monotonic()
                    used, before = self._children_cpu(), used
                    # Working: a fifth of a core or more since the last look (heartbeats
                    # and a waiting central take a few hundredths).
                    if (
                        used is not None
                        and before is not None
                        and used - before >= WORKING_CPU * (now - looked)
                    ):
                        working = now
                    looked = now
                    waited = now - t0
                    if waited > allowed and (now - working > STALL_S or waited > READY_LIMIT_S):
                        missing = ", ".join(sorted(names - ready))
                        idle = "" if used is None else f", {now - working:.0f} s idle"
                        raise TimeoutError(
                            f"not ready after {waited:.1f} s (of {allowed:.0f} s allowed "
                            f"for {len(self.children)} processes{idle}): {missing}"
                        ) from None
        except BaseException:
            self.close()
            raise
        return self

    def _children_cpu(self) -> float | None:
        """The CPU seconds this stack's processes have used, summed; None where one's
        cannot be read (no /proc, a process of another host's)."""
        total = 0.0
        for proc in self.children.values():
            used = cpu_seconds_of(proc.pid)
            if used is None:
                return None
            total += used
        return total

    def _spawn_system(self, *options: str) -> None:
        """Start the one-process system (``syndicate.allinone``), with ``options`` of its
        own; it waits for this stack's client and the processes outside it."""
        apart = sorted({*self.breakdowns, *(n for share in self.shares[1:] for n in share)})
        self._spawn(
            "system",
            "-m",
            "syndicate.allinone",
            "--scenario",
            str(self.scenario_file),
            "--mode",
            self.mode,
            "--wait-for",
            ",".join(
                [
                    self.client,
                    *(["viewer"] if self.with_viewer else []),
                    *self.real.values(),
                    *(f"{n}.{part}" for n in apart for part in ("controller", "behaviors")),
                    *apart,
                ]
            ),
            *(["--apart", ",".join(apart)] if apart else []),
            *self._leader_args(),
            "--cpu",
            self._share_cpu(0),
            *options,
        )

    @property
    def shares(self) -> list[list[str]]:
        """The fleet's robots by process in the ``cores`` placement, the system's first (its
        share smaller: the simulator, central and the leader run there too); one share of
        every robot (bar those that break down, each a process of its own) otherwise."""
        robots = [n for n in self.robots if n not in self.breakdowns]
        if self.placement != "cores":
            return [robots]
        return split_fleet(robots, self.cores)

    def _share_cpu(self, i: int) -> str:
        """Where share ``i``'s process runs: in ``cores``, each on a CPU of its own (from
        ``cpu``'s index if one is given); else ``cpu`` itself."""
        if self.placement != "cores" or self.cpu == "none":
            return self.cpu
        return str((0 if self.cpu == "auto" else int(self.cpu)) + i)

    def _site_args(self) -> list[str]:
        out = ["--world", self.world_dir] if self.world_dir else []
        return out + (["--ladders", str(self.ladders)] if self.ladders else [])

    def _leader_args(self) -> list[str]:
        out = ["--report", self.report_file] if self.report_file else []
        out += self._site_args()
        out += ["--planned", *self.planner_args] if self.planned else []
        out += ["--tree", self.tree] if self.tree else []
        for spec in self.real_specs:
            out += ["--real", spec]
        if self.real:
            out += ["--real-from", self.real_from]
            out += ["--real-frame", ",".join(str(v) for v in self.real_frame)]
            out += ["--real-drive", self.real_drive] if self.real_drive else []
        return out

    def _spawn_stand_ins(self) -> None:
        for robot, real in self.real.items():
            home = self.homes[robot]
            start = f"{home['x_m']},{home['y_m']},{home.get('theta_deg', 0.0)}"
            self._spawn(
                real,
                "-m",
                "simulator.realbot",
                "--name",
                real,
                "--mode",
                self.mode,
                "--start",
                start,
                "--frame",
                ",".join(str(v) for v in self.real_frame),
                "--kind",
                self.kinds[robot],
                *(["--drive", self.real_drive] if self.real_drive else []),
                *self.real_options,
            )

    def check(self, finish_grace: float | None = None) -> None:
        """Raise :class:`ChildDied` if a child has exited; the ones that end the run (the
        simulator, the leader, the one-process system) may exit 0 once it has started.
        With ``finish_grace``, such an exit counts as a death too when the run has not
        finished that many seconds later (a simulator stopped before the report came)."""
        now = time.monotonic()
        for name, proc in list(self.children.items()):
            code = proc.poll()
            if (
                name == "central"
                and code is not None
                and self.mode == "realtime"
                and self.central_restarts < CENTRAL_RESTARTS
            ):
                self._restart_central(code)
                continue
            finishes = (
                name in ("simulator", "leader", "system", "viewer", "planner")
                and code == 0
                and self._started
            )
            if code == 0 and name in self.breakdowns:
                continue  # it broke down as it was told to
            if code is not None and finishes:
                first = self._finished.setdefault(name, now)
                if finish_grace is not None and now - first > finish_grace:
                    self.failed = True
                    raise ChildDied(
                        name,
                        code,
                        self.log(name) + f"\nit exited before the run was over "
                        f"(nothing came for {finish_grace:.0f} s after)",
                    )
            if code is not None and not finishes:
                self.failed = True
                raise ChildDied(name, code, self.log(name))

    @property
    def pids(self) -> dict[str, int]:
        return {n: p.pid for n, p in self.children.items()}

    # ------------------------------------------------------------- running

    def start(self) -> None:
        """The caller is ready: the simulator starts its clock."""
        assert self.bus is not None and self.executive is not None
        self.executive.step(0)
        if self.mode == "realtime" and self.control_fifo:
            self._raise_pose_path()
        S.answer_ready(self.bus)
        self._started = True
        self._cpu_at_start = cpu_times()

    def _raise_pose_path(self) -> None:
        # Now, not at exec: under SCHED_FIFO the path's nine processes importing at once
        # would starve the others' start on a loaded machine (their ready checks time out).
        for name, proc in self.children.items():
            if self.on_pose_path(name) and not self.hosts.get(self.host_group(name)):
                raise_to_fifo(proc.pid, self.control_fifo)

    def cpu_load(self) -> dict:
        """What the machine's processors did since :meth:`start` (busy and stolen, in
        percent of all cores' time: :func:`syndicate.cpu.cpu_load`); empty before it."""
        return cpu_load(self._cpu_at_start, cpu_times())

    def run(self, call: Any, timeout: float = 600.0) -> Any:
        """Spawn a task on the caller's executive, start the clock, and run it to the end.

        Raises:
            tdl.UnhandledFailure: the task failed.
            ChildDied: a process of the stack died meanwhile.
        """
        assert self.executive is not None
        root = self.executive.spawn(call)
        if not self._started:
            self.start()
        deadline = time.monotonic() + timeout
        last_check = 0.0
        while not root.done:
            self.executive.step(0.02)
            now = time.monotonic()
            if now - last_check > 0.25:
                self.check()
                last_check = now
            if now > deadline:
                raise TimeoutError(f"not done after {timeout} s:\n{self.executive.dump()}")
        self.executive.raise_failure(root)
        return root

    def world(self) -> S.WorldState:
        assert self.bus is not None
        return self.bus.query(S.WorldQuery(), to="simulator", timeout=10)

    # ------------------------------------------------------------ stopping

    def close(self) -> None:
        """Stop the simulator, then every child (terminate; kill after 5 s); remove sockets."""
        try:
            if self.bus is not None and self.bus.is_connected("simulator"):
                with contextlib.suppress(ipc.IpcError):
                    self.bus.query(S.StopRequest(), to="simulator", timeout=2)
        finally:
            if self.bus is not None:
                self.bus.close()
                self.bus = None
            # Central last: a module's goodbye waits for central's answer (ipc.Module.close).
            # The process that hosts it, recording, is given the time to write the rest and
            # close the file: the command returns once the recording is complete.
            host = "system" if self.central_inside else "central"
            grace = RECORDING_CLOSE_S if self.record_file else 5.0
            stop_all(p for n, p in self.children.items() if n not in ("central", host))
            stop_all((p for n, p in self.children.items() if n == host), grace=grace)
            if self.record_file and host in self.children:
                self.recording = recording_outcome(self.record_file, self.log(host))
            if self.failed:
                self._keep_logs()
            shutil.rmtree(self.dir, ignore_errors=True)

    def _keep_logs(self) -> None:
        """After a death, every child's log is worth reading: keep them (sockets aside)."""
        kept = Path(tempfile.gettempdir()) / f"syndicate-logs-{self.dir.name}"
        kept.mkdir(exist_ok=True)
        for log in self.dir.glob("*.log"):
            shutil.copy2(log, kept / log.name)
        self.kept_logs = kept

    def __enter__(self) -> Stack:
        return self.launch()

    def __exit__(self, *exc: object) -> None:
        self.close()


# How many times a run restarts a central that dies (realtime; in lockstep a lost step
# cannot be replayed, so central's death ends the run).
CENTRAL_RESTARTS = 3
# The groups of processes a run can place on other hosts (Stack(hosts=...), --host).
HOST_GROUPS = ("central", "system", "robots")


# How long the process that hosts central may take to close a recording (its recording
# process writes what it has been handed, then the file's summary).
RECORDING_CLOSE_S = 90.0
_CLOSED_LINE = re.compile(
    r"central: recording closed: (\d+) messages, (\d+) lost(?:; failed: (.*))?"
)


def recording_outcome(path: str, central_log: str) -> dict[str, Any]:
    """What a run's recording holds once central has closed it: ``messages``, ``dropped``
    (what central handed it and it did not write), ``complete`` (its summary written: any
    reader opens it), ``span_s`` (first to last message, on its log clock), and ``error``
    (why it is not complete, or lost anything; empty if neither)."""
    said = _CLOSED_LINE.findall(central_log)
    lost, failed = (int(said[-1][1]), said[-1][2]) if said else (0, "")
    if not said:
        failed = "central did not say that it closed the recording (stopped before it could)"
    try:
        if path.endswith(".mcap"):
            summary = summarize(path)
            messages, complete, span = summary.messages, summary.complete, summary.span_s
            lost = max(lost, summary.dropped or 0)  # what the file's own metadata says
            failed = failed or ("" if complete else summary.why)
        else:
            messages, complete, span = sum(1 for _ in ipc.read_recording(path)), True, 0.0
    except (OSError, ValueError) as exc:
        messages, complete, span, failed = 0, False, 0.0, failed or str(exc)
    if lost and not failed:
        failed = f"{lost} messages lost"
    return {
        "file": path,
        "messages": messages,
        "dropped": lost,
        "complete": complete and not lost,
        "span_s": round(span, 6),
        "error": failed,
    }


def split_fleet(robots: list[str], processes: int, system: float = SYSTEM_SHARE) -> list[list[str]]:
    """``robots`` in ``processes`` shares of consecutive robots (a cell's together: they work
    together), the first (the system's) ``system`` of the others' size."""
    if processes <= 1:
        return [list(robots)]
    weights = [system] + [1.0] * (processes - 1)
    total, shares, at = sum(weights), [], 0
    for k, w in enumerate(weights):
        end = len(robots) if k == processes - 1 else at + round(len(robots) * w / total)
        shares.append(robots[at:end])
        at = end
    return shares


def _subject(msg_type: type, *senders: str) -> ipc.Subject:
    """A permission for messages that name their robot in a field called ``robot``."""
    return ipc.Subject(ipc.spec_of(msg_type).fields.index("robot"), senders)


def deliberative(name: str) -> bool:
    """Whether the child ``name`` is of the deliberative layers (a robot's executive,
    the leader, the planner, the viewer), not of the control loop."""
    return name in ("leader", "planner", "viewer") or name.endswith(".executive")


def stop_all(children: Any, grace: float = 5.0) -> None:
    """Terminate the processes, kill what is left after ``grace`` seconds, and reap them all."""
    procs = list(children)
    for p in procs:
        if p.poll() is None:
            p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.05, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
