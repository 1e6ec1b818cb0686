"""What the leader knows of each robot: name (from its kind), kind, workspace and state.

The planning layer can then hand the leader tasks as small as "insert a rib
at Station1": the leader looks up which robots are in that workspace and
free, and assigns them (architecture.md, Toward planning: workspaces).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from syndicate.world import Factory, Member


@dataclass
class RobotRecord:
    name: str
    kind: str
    workspace: str | None
    carrying: str = ""  # the part it holds
    hold: int = -1  # which hold of that part (index along it), -1: none
    free: bool = True  # free to be given a task
    lost: bool = False  # it left the bus (broke down): never free again


@dataclass
class Fleet:
    factory: Factory
    robots: dict[str, RobotRecord] = field(default_factory=dict)

    @classmethod
    def of(cls, factory: Factory, roster: list[Member]) -> Fleet:
        fleet = cls(factory)
        for m in roster:
            fleet.robots[m.name] = RobotRecord(
                m.name, m.kind, factory.region_of(m.home.x, m.home.y)
            )
        return fleet

    def free(self, kind: str, workspace: str | None = None) -> list[str]:
        """Free robots of a kind (in a workspace), in name order."""
        return sorted(
            (
                r.name
                for r in self.robots.values()
                if r.kind == kind
                and r.free
                and not r.lost
                and (workspace is None or r.workspace == workspace)
            ),
            key=natural,
        )

    def claim(self, names: list[str]) -> None:
        for n in names:
            if not self.robots[n].free:
                raise ValueError(f"{n} is not free")
            self.robots[n].free = False

    def lose(self, name: str) -> None:
        """A robot left the bus (its executive is gone): it is given nothing more."""
        if name in self.robots:
            self.robots[name].lost = True

    def release(self, names: list[str]) -> None:
        for n in names:
            self.robots[n].free = True

    def moved(self, name: str, x: float, y: float) -> None:
        """Re-sample where a robot is after an action (the paper's defense): its workspace."""
        self.robots[name].workspace = self.factory.region_of(x, y)

    def resample(self, state: Any, names: list[str]) -> None:
        """Re-sample where these robots are from a world state (after an action)."""
        for r in state.robots:
            if r.name in names:
                self.moved(r.name, r.x, r.y)

    def table(self) -> list[dict]:
        return [vars(r).copy() for r in sorted(self.robots.values(), key=lambda r: r.name)]


def natural(name: str) -> tuple:
    """A sort key that puts ``spar-carrier-9`` before ``spar-carrier-10``."""
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name))


def holds(length: float, max_span: float = 1.7) -> list[float]:
    """Hold points along a spar of ``length`` m (offsets from its centre): as many carriers
    as it takes for no more than ``max_span`` m of spar per carrier, at least two, evenly."""
    if length <= 0:
        raise ValueError(f"spar length must be > 0 m, got {length}")
    n = max(2, math.ceil(length / max_span))
    return [length * ((i + 0.5) / n - 0.5) for i in range(n)]
