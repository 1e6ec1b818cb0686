"""The whole stack on a site of ladders, in lockstep, beside its floor.

A site of ``ladders`` copies of the default world (:func:`syndicate.site.load_site`), the
planner handing down the steps, started as ``syndicate demo --ladders N`` starts it
(:func:`syndicate.demo.stack_of`), in a placement. The run is timed over a window of
simulated time past its start (the planner's first plan, the robots' first moves), from
the simulator's own step numbers: the wall seconds that window takes, as a real-time
factor. The floor beside it is the bare tick/answer loop (:mod:`benchmarks.floor`) over as
many answering processes as the run has besides the simulator, measured just before and
just after the run (the best kept). Memory: every process of the stack, added up (RSS,
read from ``/proc`` at the window's end).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from benchmarks.floor import floor_rtf
from simulator.messages import CollisionEvent, Poses
from syndicate.demo import _process_count, stack_of
from syndicate.options import RunOptions
from syndicate.site import load_site

STEP_S = 0.02  # the default world's step


@dataclass
class StackRun:
    """One timed window of a site's run."""

    ladders: int
    placement: str
    processes: int  # central aside
    rtf: float  # simulated seconds a wall second, over the window
    floor_rtf: float  # the bare loop over as many processes, beside it
    rss_mb: float  # every process of the stack, added up
    collisions: int
    cpu_per_sim_s: float  # CPU seconds (all the stack's processes) a simulated second

    @property
    def over_floor(self) -> float:
        return self.rtf / self.floor_rtf


def rss_mb(pids: list[int]) -> float:
    """The resident memory of ``pids``, added up (MB)."""
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/status") as f:
                total += next(int(ln.split()[1]) for ln in f if ln.startswith("VmRSS:"))
        except (OSError, StopIteration):
            continue  # gone
    return total / 1024


def time_site(
    ladders: int, placement: str, skip_s: float = 10.0, window_s: float = 40.0, floor_ticks=500
) -> StackRun:
    """Run a site of ``ladders`` in ``placement`` and time ``window_s`` simulated seconds
    after its first ``skip_s``."""
    opts = RunOptions(placement=placement, ladders=ladders, planner=True)
    site = load_site(None, ladders)
    count = _process_count(opts, site, True)
    answerers = max(1, count - 1)  # all but the simulator
    floors = [floor_rtf(floor_ticks, answerers, STEP_S)]
    steps: list[int] = []
    collisions: list[CollisionEvent] = []
    with stack_of(opts, site, True) as stack:
        assert stack.bus is not None
        stack.bus.subscribe(Poses, lambda m, e: steps.append(m.step), queue_length=1)
        stack.bus.subscribe(CollisionEvent, lambda m, e: collisions.append(m))
        stack.start()
        first = round(skip_s / STEP_S)
        while not steps or steps[-1] < first:
            stack.bus.listen(0.05)
            stack.check()
        s0, t0, c0 = steps[-1], time.perf_counter(), stack._children_cpu() or 0.0
        last = s0 + round(window_s / STEP_S)
        while steps[-1] < last:
            stack.bus.listen(0.05)
            stack.check()
        wall = time.perf_counter() - t0
        cpu = (stack._children_cpu() or 0.0) - c0
        memory = rss_mb([p.pid for p in stack.children.values()])
        simulated = (steps[-1] - s0) * STEP_S
    floors.append(floor_rtf(floor_ticks, answerers, STEP_S))
    return StackRun(
        ladders,
        placement,
        count,
        simulated / wall,
        max(floors),
        memory,
        len(collisions),
        cpu / simulated,
    )
