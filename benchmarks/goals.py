"""Goals handed straight to the controllers, as each robot's own behaviours would hand them.

Central lets only a robot's own behaviours or executive send a goal for it (the
launcher's permissions: a command is for one robot). A benchmark without the behavioral
layer speaks as each robot's behaviours, one module each; the goals it sent from its
own module were dropped, and sim.py and scale.py timed idle controllers from
2026-12-22 on (found 2026-12-25: no robot moved, no pose reached a controller).
"""

from __future__ import annotations

import ipc
from behaviors.messages import Goal, GoalStatus


def give_goals(stack, goals: list[Goal]) -> list[GoalStatus]:
    """Send each goal to its robot's controller from ``<robot>.behaviors``; returns the
    list the controllers' "active" statuses are gathered in (on ``stack.bus``), so that a
    benchmark can tell that every controller took its goal."""
    took: list[GoalStatus] = []
    stack.bus.subscribe(GoalStatus, lambda m, e: took.append(m) if m.state == "active" else None)
    for g in goals:
        with ipc.Module(f"{g.robot}.behaviors", stack.address, keys=stack.keys) as m:
            m.publish(g, to=f"{g.robot}.controller")
            m.listen(0.01)
    return took


def all_took(took: list[GoalStatus], goals: list[Goal]) -> None:
    """Raise unless every goal's controller said it took it."""
    missing = {g.robot for g in goals} - {s.robot for s in took}
    if missing:
        raise RuntimeError(f"no controller took its goal: {sorted(missing)}")
