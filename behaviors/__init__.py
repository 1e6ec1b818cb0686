"""behaviors: the behavioral layer, the robot controller and the motion primitives.

- :mod:`behaviors.controller`: velocity modes for omnidirectional bases (line,
  rotation in place, rotation about a point, finalization, jump detection).
- :mod:`behaviors.blocks`: closed-loop behavior blocks, one process per robot.
- :mod:`behaviors.plans`: motion profiles and plans; group limits; the pole of a motion.
- :mod:`behaviors.tasks`: every behavior and the group primitives as TDL tasks.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> the module that defines it, imported on first use (PEP 562): a controller's
# process does not load the executive (tdl) that the tasks need.
_LAZY = {
    "BehaviorFailed": "behaviors.tasks",
    "Behaviors": "behaviors.blocks",
    "Contact": "behaviors.messages",
    "Controller": "behaviors.controller",
    "LinePlan": "behaviors.plans",
    "Motion": "behaviors.messages",
    "Profile": "behaviors.plans",
    "RealRobotLost": "behaviors.tasks",
    "RotateAboutPlan": "behaviors.plans",
    "RotatePlan": "behaviors.plans",
    "follow": "behaviors.tasks",
    "grab": "behaviors.tasks",
    "group_grab": "behaviors.tasks",
    "group_move": "behaviors.tasks",
    "group_rotate": "behaviors.tasks",
    "group_translate": "behaviors.tasks",
    "heading": "behaviors.tasks",
    "hold": "behaviors.tasks",
    "lift": "behaviors.tasks",
    "move_to": "behaviors.tasks",
    "move_until_contact": "behaviors.tasks",
    "pole": "behaviors.plans",
    "release": "behaviors.tasks",
    "rotate": "behaviors.tasks",
    "rotate_about": "behaviors.tasks",
    "rotation_limits": "behaviors.plans",
    "translate": "behaviors.tasks",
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
