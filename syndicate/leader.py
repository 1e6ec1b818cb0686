"""The leader: the group-level executive that runs the assembly and writes the run report.

Run: ``python -m syndicate.leader [--mode lockstep] [--report FILE]``. It
spawns :func:`syndicate.assembly.assemble_wing_ladder` before it says it is ready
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
import syndicate.assembly as tasks
import syndicate.steps  # noqa: F401 - the steps the planner hands down
from behaviors.messages import ControllerStatsQuery
from ipc import ClockTick
from simulator.geometry import Pose
from simulator.messages import StopRequest, answer_ready
from simulator.model import DRIVES
from syndicate import usertree
from syndicate.hybrid import parse_frame, parse_roles
from syndicate.layout import LayoutError
from syndicate.messages import Floor, PlanDone, PlanDoneAck, RegionShape, Report
from syndicate.report import report, site_report
from syndicate.site import load_site
from syndicate.state import install, site_states
from syndicate.taskevents import task_events
from tdl import Executive, UnhandledFailure


def floor(regions: Any, obstacles: dict[str, Any] | None = None) -> Floor:
    """The floor's regions, then its obstacles (kind ``obstacle``), as a message (outlines
    counter-clockwise, m)."""
    from shapely.geometry.polygon import orient

    shapes = [(r.name, r.kind, r.polygon) for r in regions]
    shapes += [(n, "obstacle", g) for n, g in (obstacles or {}).items()]
    return Floor(
        [
            RegionShape(n, k, [(x, y) for x, y in orient(g).exterior.coords[:-1]])
            for n, k, g in shapes
        ]
    )


def stopped_error(stopped: dict[str, Any]) -> str:
    """A run the planner stopped, in words: when, why, which role is left without a robot,
    and the steps that can no longer be done."""
    steps = stopped["steps"]
    short = "; ".join(stopped["unstaffed"])
    return (
        f"stopped at {stopped['sim_time_s']:.1f} s: {stopped['why']}"
        + (f"; {short}" if short else "")
        + f"; {len(steps)} steps can no longer be done: {', '.join(steps)}"
    )


def _json_or_text(value: Any) -> Any:
    """A root task's result for the report: as JSON data where it is, else its text."""
    from ipc.mcap import to_json

    data = to_json(value)
    try:
        json.dumps(data)
    except (TypeError, ValueError):
        return repr(value)
    return data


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
        ladders: int = 0,
        planned: bool = False,
    ) -> None:
        self.bus, self.report_file = bus, report_file
        self.site = load_site(world or None, ladders or None)
        self.executive = Executive(bus, agent_timeout=10.0, publish_events=task_events())
        self.states = self._states(bus, tree)
        self.state = install(self.executive, *self.states)
        for st in self.states:  # a role is the robot's, in whichever cell it works
            st.play_real(real or {})
        # The root: the wing-ladder assembly (one per cell of a site), a user's own tree
        # (syndicate run), or none: the planner hands the steps down (--planned).
        self.planned, self.tree = planned, tree
        self.account: dict | None = None  # the planner's, when it is over
        if tree:
            self.root_call = usertree.root(tree)
        elif planned:
            self.root_call = None
        elif len(self.states) > 1:
            self.root_call = tasks.assemble_site()
        else:
            self.root_call = tasks.assemble_wing_ladder()
        bus.subscribe(PlanDone, self._plan_done)
        bus.on_disconnect(self.state.fleet.lose)  # a robot's executive gone: it broke down
        self.root: Any = None
        self.code: int | None = None  # set when finished: 0 ok, 1 the assembly failed
        self.collided = False  # stopped at an unintended collision, the tasks not done
        self.t0 = 0.0
        self.wall: float | None = None  # wall seconds of the assembly, once it has ended
        self.stats: dict[str, Any] = {}  # controller -> its pose-age figures (None: no answer)
        bus.subscribe(ClockTick, self._begin)
        bus.on_idle(self._check_over)
        answer_ready(bus)

    def _states(self, bus: ipc.Module, tree: str) -> list:
        # A user's tree may use the assembly's steps (syndicate.steps) where the world has
        # what they need; a world with no ladder layout (its own robots only) runs without.
        if not tree:
            return site_states(self.site, bus)
        try:
            return site_states(self.site, bus)
        except (LayoutError, StopIteration, KeyError, ValueError):
            return site_states(self.site, bus, assembly=False)

    def _plan_done(self, m: PlanDone, env: ipc.Envelope) -> PlanDoneAck:
        self.account = json.loads(m.json)
        return PlanDoneAck(True)

    def _begin(self, tick: ClockTick, env: ipc.Envelope) -> None:
        # The assembly starts with the clock (the first tick): deterministic, and after
        # the launcher is listening.
        if not self.t0:
            self.t0 = time.monotonic()
            origin = self.bus.clock.now() if not self.bus.clock.simulated else 0.0
            for st in self.states:
                st.origin = origin
            self.bus.publish(floor(self.site.regions.values(), self.site.obstacles))
            if self.root_call is not None:
                self.root = self.executive.spawn(self.root_call)
            # From now on the leader takes simulated time from what it receives (and
            # ticks only while it has timers): not woken at every step.
            self.bus.unsubscribe(ClockTick, self._begin)

    def poll(self) -> None:
        """Run what is due; once the assembly has ended, report and stop the simulator."""
        self.executive.step(0)
        self._check_over()

    def _check_over(self) -> None:
        # Also whenever the bus module goes idle (ipc.Module.on_idle): the end is noticed
        # in the simulated step the last handler ended it in, whatever the threads do.
        if self.wall is not None:  # already ending
            return
        done = (
            self.account is not None if self.planned else self.root is not None and self.root.done
        )
        # A run that collides has failed: it stops at the step its first unintended
        # collision is seen in, as a real cell stops, instead of driving on through parts
        # that interpenetrate (what follows would be the first one's consequences).
        self.collided = not done and bool(self.state.collisions)
        if not (done or self.collided):
            return
        # Ask every controller for its pose-age figures without blocking: in the
        # one-process placement they answer from this very loop.
        self.wall = time.monotonic() - self.t0
        names = [f"{m.name}.controller" for m in self.site.roster]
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
        ok, error = True, ""
        if self.planned:
            failed = self.account["failed"] if self.account is not None else {}
            stopped = self.account.get("stopped") if self.account is not None else None
            if stopped:
                ok, error = False, stopped_error(stopped)
            elif failed:
                ok, error = False, "; ".join(f"{s}: {why}" for s, why in failed.items())
        else:
            try:
                self.executive.raise_failure(self.root)
            except UnhandledFailure as exc:
                ok, error = False, str(exc)
        if len(self.states) > 1 or self.planned:
            data = site_report(self.states, self.bus, self.wall, ok, error, got, self.account)
        else:
            data = report(self.state, self.bus, self.wall, ok, error, got)
        if self.collided:
            data["error"] += " (the run stopped there)"
        if self.tree and self.root is not None:  # a user's tree: what its root returned
            data["result"] = _json_or_text(self.root.result)
        ok = data["ok"]
        code = 0 if ok else 1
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
    ap.add_argument("--real-drive", default="omni", choices=DRIVES, help="the real bases' drive")
    ap.add_argument("--ladders", type=int, default=0, metavar="N")
    ap.add_argument("--planned", action="store_true", help="the planner hands the steps down")
    ap.add_argument("--detail", default="full", help="the planner's level of detail")
    ap.add_argument("--budget", type=float, default=2.0, help="the planner's CP-SAT seconds")


def real_roles(args: argparse.Namespace) -> dict:
    x, y, deg = parse_frame(args.real_frame)
    return parse_roles(args.real, args.real_from, Pose(x, y, math.radians(deg)), args.real_drive)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.leader")
    ap.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--report", default="")
    ap.add_argument("--world", default="", help="a world folder (default: the package's world)")
    add_real_arguments(ap)
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    bus = ipc.Module("leader", args.central, clock=ipc.lockstep_clock(args.mode == "lockstep"))
    leader = Leader(
        bus, args.report, args.world, real_roles(args), args.tree, args.ladders, args.planned
    )

    def loop() -> None:
        while leader.code is None:
            bus.listen(0.05)
            leader.poll()

    ipc.run(bus, loop)
    return leader.code if leader.code is not None else 130


if __name__ == "__main__":
    sys.exit(main())
