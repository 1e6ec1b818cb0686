"""simulator: a pymunk 2D world of omnidirectional robots and parts, on the bus.

Robot poses are the exact integral of their commanded body twists (or come
from another pose source); parts can be grabbed by one or several robots and
move rigidly with them; collision layers, contact sensors and collision
events; lockstep and realtime clock modes. See ``docs/simulator.md``.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> the module that defines it, imported on first use (PEP 562): a robot's
# processes import simulator.geometry and simulator.messages only, not the pymunk
# world, shapely and numpy (about 15 MB each process).
_LAZY = {
    "Pose": "simulator.geometry",
    "integrate": "simulator.geometry",
    "twist_to": "simulator.geometry",
    "wrap": "simulator.geometry",
    "DataError": "simulator.model",
    "PartSpec": "simulator.model",
    "ObstacleSpec": "simulator.model",
    "RobotKind": "simulator.model",
    "RobotSpec": "simulator.model",
    "Scenario": "simulator.model",
    "Shape": "simulator.model",
    "load_kinds": "simulator.model",
    "load_scenario": "simulator.model",
    "parse_scenario": "simulator.model",
    "Simulator": "simulator.process",
    "Collision": "simulator.world",
    "CommandedVelocity": "simulator.world",
    "Contact": "simulator.world",
    "PoseSource": "simulator.world",
    "World": "simulator.world",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'simulator' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "Collision",
    "CommandedVelocity",
    "Contact",
    "DataError",
    "ObstacleSpec",
    "PartSpec",
    "Pose",
    "PoseSource",
    "RobotKind",
    "RobotSpec",
    "Scenario",
    "Shape",
    "Simulator",
    "World",
    "integrate",
    "load_kinds",
    "load_scenario",
    "parse_scenario",
    "twist_to",
    "wrap",
]
