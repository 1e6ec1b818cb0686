"""The simulator's side of the real/sim switch: real robots heard on the bus, and a pose
source that makes a simulated robot track one (the paper's combined design, section IX).

:class:`RealLinks` keeps, for every real robot heard from, its latest odometry
and heartbeat and the relation of its clock to the bus clock (probed every
:data:`PROBE_PERIOD_S`, fitted over the last :data:`PROBE_WINDOW` exchanges,
:func:`simulator.frames.fit_clock`). :class:`Tracking` is the pose source of a
switched robot: the real robot's odometry, extrapolated by its own twist to
now and mapped through the transform into the simulation's frame; an odometry
older than ``max_age_s`` is not used (the pose is held and counted stale).
"""

from __future__ import annotations

import contextlib
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import ipc
from simulator import messages as M
from simulator.frames import ClockFit, fit_clock
from simulator.geometry import Pose, integrate

PRESENCE_S = 0.5  # s (bus clock): silent this long (5 heartbeats), a real robot is lost
PROBE_PERIOD_S = 0.2
PROBE_WINDOW = 40


@dataclass
class RealLink:
    name: str
    heard: float = float("-inf")  # bus time of its last heartbeat
    clock: str = "wall"
    odometry: M.RealOdometry | None = None
    received: float = float("-inf")  # bus time the odometry came
    exchanges: deque = field(default_factory=lambda: deque(maxlen=PROBE_WINDOW))
    fit: ClockFit | None = None
    probes: int = 0

    def present(self, now: float) -> bool:
        return now - self.heard <= PRESENCE_S

    def age(self, now: float) -> float:
        """How old its latest odometry is on the bus clock (by the clock fit, else by when
        it arrived)."""
        o = self.odometry
        if o is None:
            return float("inf")
        if self.fit is not None:
            return now - self.fit.to_local(o.stamp)
        return now - self.received

    def pose(self, now: float) -> Pose | None:
        """Its pose in its own frame now: the latest odometry, moved on by its twist for
        that odometry's age."""
        o = self.odometry
        if o is None:
            return None
        age = max(0.0, self.age(now))
        return integrate(Pose(o.x, o.y, o.theta), o.vx, o.vy, o.omega, min(age, 0.5))


class RealLinks:
    """Every real robot the simulator has heard from, kept up on its bus module."""

    def __init__(self, bus: ipc.Module) -> None:
        self.bus = bus
        self.links: dict[str, RealLink] = {}
        bus.subscribe(M.RealOdometry, self._on_odometry)
        bus.subscribe(M.RealHeartbeat, self._on_heartbeat)
        bus.add_timer(PROBE_PERIOD_S, lambda t, now: self._probe(now))

    def link(self, name: str) -> RealLink:
        if name not in self.links:
            self.links[name] = RealLink(name)
        return self.links[name]

    def _on_odometry(self, m: M.RealOdometry, env: Any) -> None:
        link = self.link(m.robot)
        link.odometry, link.received = m, self.bus.clock.now()

    def _on_heartbeat(self, m: M.RealHeartbeat, env: Any) -> None:
        link = self.link(m.robot)
        link.heard, link.clock = self.bus.clock.now(), m.clock

    def _probe(self, now: float) -> None:
        for link in self.links.values():
            if not link.present(now):
                continue
            link.probes += 1
            self.bus.query_notify(
                M.TimeProbe(now),
                lambda r, env, lk=link: self._answered(lk, r),
                to=link.name,
                timeout=1.0,
                on_error=lambda exc: None,  # a lost probe is no news: presence says it
            )

    def _answered(self, link: RealLink, r: M.TimeReply) -> None:
        link.exchanges.append((r.sent, r.remote, self.bus.clock.now()))
        if len(link.exchanges) >= 2:
            # All in one instant (lockstep's first step) fits nothing yet: wait for more.
            with contextlib.suppress(ValueError):
                link.fit = fit_clock(list(link.exchanges))


class Tracking:
    """A switched robot's pose source: the real robot's, through ``transform``."""

    def __init__(self, link: RealLink, transform: Pose, max_age: float, now) -> None:
        self.link, self.transform, self.max_age, self.now = link, transform, max_age, now
        self.stale = 0

    def current(self) -> Pose | None:
        t = self.now()
        if self.link.age(t) > self.max_age:
            return None
        p = self.link.pose(t)
        return None if p is None else self.transform.compose(p)

    def advance(self, robot: Any, dt: float) -> Pose:
        p = self.current()
        if p is None:
            self.stale += 1
            return robot.pose
        return p
