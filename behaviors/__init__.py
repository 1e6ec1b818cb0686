"""behaviors: the behavioral layer, the robot controller and the motion primitives.

- :mod:`behaviors.controller`: velocity modes for omnidirectional bases (line,
  rotation in place, rotation about a point, finalization, jump detection).
- :mod:`behaviors.blocks`: closed-loop behavior blocks, one process per robot.
- :mod:`behaviors.plans`: motion profiles and plans; group limits; the pole of a motion.
- :mod:`behaviors.tasks`: every behavior and the group primitives as TDL tasks.
"""

from behaviors.blocks import Behaviors
from behaviors.controller import Controller
from behaviors.messages import Contact, Motion
from behaviors.plans import (
    LinePlan,
    Profile,
    RotateAboutPlan,
    RotatePlan,
    pole,
    rotation_limits,
    translation_limits,
)
from behaviors.tasks import (
    BehaviorFailed,
    RealRobotLost,
    follow,
    grab,
    group_grab,
    group_move,
    group_rotate,
    group_translate,
    heading,
    hold,
    lift,
    move_to,
    move_until_contact,
    release,
    rotate,
    rotate_about,
    translate,
)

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
