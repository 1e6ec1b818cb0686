"""The leader: the group-level executive that runs the assembly and writes the run report.

Run: ``python -m syndicate.leader [--mode lockstep] [--report FILE]``. It
spawns :func:`syndicate.tasks.assemble_wing_ladder` before it says it is ready
(so in lockstep the first step sees it), runs it on the simulated clock, then
publishes the run report, stops the simulator and exits (1 if the assembly failed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import ipc
import syndicate.tasks as tasks
from behaviors.messages import ControllerStatsQuery
from ipc import ClockTick
from simulator.geometry import Pose
from simulator.messages import StopRequest, answer_ready
from syndicate import usertree
from syndicate.fleet import Fleet
from syndicate.hybrid import parse_frame, parse_roles
from syndicate.messages import Report
from syndicate.report import report
from syndicate.state import LeaderState, install, task_events
from syndicate.world import load_world
from tdl import Executive, UnhandledFailure


class Leader:
    """The leader on a bus module: starts the assembly at the first clock tick; when it is
    over, publishes (and writes) the run report and stops the simulator.

    Cooperative: :meth:`poll` does what is due without blocking, so the leader can
    share a process loop with other modules (the one-process placement).
    """

    def __init__(
        self,
        bus: ipc.Module,
        report_file: str = "",
        world: str = "",
        real: dict | None = None,
        tree: str = "",
    ) -> None:
        self.bus, self.report_file = bus, report_file
        world_ = load_world(directory=world or None)
        self.executive = Executive(bus, agent_timeout=10.0, publish_events=task_events())
        fleet = Fleet.of(world_.factory, world_.roster)
        self.state = install(LeaderState(world_, fleet, bus, assembly=not tree))
        self.state.real = dict(real or {})
        # The root: the wing-ladder assembly, or a user's own tree (syndicate run).
        self.root_call = usertree.root(tree) if tree else tasks.assemble_wing_ladder()
        self.root: Any = None
        self.code: int | None = None  # set when finished: 0 ok, 1 the assembly failed
        self.t0 = 0.0
        self.wall: float | None = None  # wall seconds of the assembly, once it has ended
        self.stats: dict[str, Any] = {}  # controller -> its pose-age figures (None: no answer)
        bus.subscribe(ClockTick, self._begin)
        answer_ready(bus)

    def _begin(self, tick: ClockTick, env: ipc.Envelope) -> None:
        # The assembly starts with the clock (the first tick): deterministic, and after
        # the launcher is listening.
        if self.root is None:
            self.t0 = time.monotonic()
            self.state.origin = self.bus.clock.now() if not self.bus.clock.simulated else 0.0
            self.root = self.executive.spawn(self.root_call)
            # From now on the leader takes simulated time from what it receives (and
            # ticks only while it has timers): not woken at every step.
            self.bus.unsubscribe(ClockTick, self._begin)

    def poll(self) -> None:
        """Run what is due; once the assembly has ended, report and stop the simulator."""
        self.executive.step(0)
        if self.root is None or not self.root.done or self.wall is not None:
            return
        # Ask every controller for its pose-age figures without blocking: in the
        # one-process placement they answer from this very loop.
        self.wall = time.monotonic() - self.t0
        names = [f"{m.name}.controller" for m in self.state.world.roster]
        for name in names:
            self.bus.query_notify(
                ControllerStatsQuery(),
                lambda reply, env, n=name: self._got(n, reply, len(names)),
                to=name,
                timeout=10,
                on_error=lambda exc, n=name: self._got(n, None, len(names)),
            )

    def _got(self, name: str, stats: Any, expected: int) -> None:
        self.stats[name] = stats
        if len(self.stats) < expected or self.code is not None:
            return
        got = list(self.stats.values())
        assert self.wall is not None
        try:
            self.executive.raise_failure(self.root)
            data, code = report(self.state, self.bus, self.wall, True, "", got), 0
        except UnhandledFailure as exc:
            data, code = report(self.state, self.bus, self.wall, False, str(exc), got), 1
        text = json.dumps(data, indent=2)
        if self.report_file:
            with open(self.report_file, "w") as f:
                f.write(text + "\n")
        self.bus.publish(Report(text))
        self.bus.query(StopRequest(), to="simulator", timeout=10)
        self.code = code


def add_real_arguments(ap: argparse.ArgumentParser) -> None:
    """The options shared by the processes that run the leader: the real/sim switch's, and
    a user's tree (``--tree FILE.py[:TASK]``)."""
    ap.add_argument("--tree", default="", metavar="FILE.py[:TASK]")
    ap.add_argument("--real", action="append", default=[], metavar="ROBOT=REAL")
    ap.add_argument("--real-from", default="", metavar="STEP")
    ap.add_argument("--real-frame", default="0,0,0", metavar="X,Y,DEG")


def real_roles(args: argparse.Namespace) -> dict:
    x, y, deg = parse_frame(args.real_frame)
    return parse_roles(args.real, args.real_from, Pose(x, y, math.radians(deg)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.leader")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--report", default="")
    ap.add_argument("--world", default="", help="a world folder (default: the package's world)")
    add_real_arguments(ap)
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    bus = ipc.Module("leader", args.central, clock=ipc.lockstep_clock(args.mode == "lockstep"))
    leader = Leader(bus, args.report, args.world, real_roles(args), args.tree)

    def loop() -> None:
        while leader.code is None:
            bus.listen(0.05)
            leader.poll()

    ipc.run(bus, loop)
    return leader.code if leader.code is not None else 130


if __name__ == "__main__":
    sys.exit(main())
