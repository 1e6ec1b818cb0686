"""behaviors: the behavioral layer, the robot controller and the motion primitives.

- :mod:`behaviors.controller`: velocity modes for omnidirectional bases (line,
  rotation in place, rotation about a point, finalization, jump detection).
- :mod:`behaviors.blocks`: closed-loop behavior blocks, one process per robot.
- :mod:`behaviors.registry`: the behaviours, one table (a new one: one entry).
- :mod:`behaviors.plans`: motion profiles and plans; group limits; the pole of a motion.
- :mod:`behaviors.commands`: every behavior and the group primitives as TDL tasks.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> the module that defines it, imported on first use (PEP 562): a controller's
# process does not load the executive (tdl) that the tasks need.
_LAZY = {
    "BEHAVIORS": "behaviors.registry",
    "BehaviorFailed": "behaviors.commands",
    "BehaviorKind": "behaviors.registry",
    "Behaviors": "behaviors.blocks",
    "Contact": "behaviors.messages",
    "Controller": "behaviors.controller",
    "LinePlan": "behaviors.plans",
    "Motion": "behaviors.messages",
    "Profile": "behaviors.plans",
    "RealRobotLost": "behaviors.commands",
    "GroupInfeasible": "behaviors.commands",
    "RotateAboutPlan": "behaviors.plans",
    "RotatePlan": "behaviors.plans",
    "behave": "behaviors.commands",
    "behavior": "behaviors.registry",
    "follow": "behaviors.commands",
    "grab": "behaviors.commands",
    "group_grab": "behaviors.commands",
    "group_move": "behaviors.commands",
    "group_rotate": "behaviors.commands",
    "group_translate": "behaviors.commands",
    "heading": "behaviors.commands",
    "hold": "behaviors.commands",
    "lift": "behaviors.commands",
    "move_to": "behaviors.commands",
    "move_until_contact": "behaviors.commands",
    "pole": "behaviors.plans",
    "release": "behaviors.commands",
    "rotate": "behaviors.commands",
    "rotate_about": "behaviors.commands",
    "rotation_limits": "behaviors.plans",
    "translate": "behaviors.commands",
    "translation_limits": "behaviors.plans",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'behaviors' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "BehaviorFailed",
    "Behaviors",
    "Contact",
    "Controller",
    "GroupInfeasible",
    "LinePlan",
    "Motion",
    "Profile",
    "RealRobotLost",
    "RotateAboutPlan",
    "RotatePlan",
    "follow",
    "grab",
    "group_grab",
    "group_move",
    "group_rotate",
    "group_translate",
    "heading",
    "hold",
    "lift",
    "move_to",
    "move_until_contact",
    "pole",
    "release",
    "rotate",
    "rotate_about",
    "rotation_limits",
    "translate",
    "translation_limits",
]
