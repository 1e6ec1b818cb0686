"""simulator: a pymunk 2D world of omnidirectional robots and parts, on the bus.

Robot poses are the exact integral of their commanded body twists (or come
from another pose source); parts can be grabbed by one or several robots and
move rigidly with them; collision layers, contact sensors and collision
events; lockstep and realtime clock modes. See ``docs/simulator.md``.
"""

from simulator.geometry import Pose, integrate, twist_to, wrap
from simulator.model import (
    DataError,
    PartSpec,
    RobotKind,
    RobotSpec,
    Scenario,
    Shape,
    load_kinds,
    load_scenario,
    parse_scenario,
)
from simulator.process import Simulator
from simulator.world import Collision, CommandedVelocity, Contact, PoseSource, World

__all__ = [
    "Collision",
    "CommandedVelocity",
    "Contact",
    "DataError",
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
