"""The behaviours a robot's behavioral layer runs, in one table: a new one is one entry.

Two sorts:

- a **motion** is a list of controller goals (``goals``: from the robot's name, the
  request's numbers and texts), run one after the other; its timeout scales with the
  controller's plans (:mod:`behaviors.blocks`);
- an **action** asks the simulator (or a robot's driver) once (``ask``: the request to
  send; ``answer``: what its reply means, as (ok, reason, the result's fields)), or holds
  for a time (``hold_s``).

Entries come from this module, and from the modules named in ``$SYNDICATE_BEHAVIORS``
(comma-separated), which every behavioral process imports when it starts: a user's own
behaviour for their robots is a module of theirs that calls :func:`behavior`. A task tree
runs any behaviour with :func:`behaviors.commands.behave`.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from behaviors import messages as M
from simulator import messages as S

ENV_VAR = "SYNDICATE_BEHAVIORS"

Goals = Callable[[str, dict[str, float], dict[str, str]], list[M.Goal]]


@dataclass(frozen=True)
class BehaviorKind:
    """One behaviour (see the module's docstring); exactly one of ``goals``, ``ask`` (with
    ``answer``) and ``hold_s`` is given. ``until_contact``: a motion that ends at the first
    contact (of the robot named by the request's ``sensor`` text, itself by default, with
    the request's part if it names one); one that ends without a contact fails."""

    name: str
    goals: Goals | None = None
    ask: Callable[[str, M.BehaviorRequest], Any] | None = None
    answer: Callable[[Any, M.BehaviorRequest], tuple[bool, str, dict[str, Any]]] | None = None
    hold_s: Callable[[M.BehaviorRequest], float] | None = None
    until_contact: bool = False

    @property
    def motion(self) -> bool:
        return self.goals is not None


BEHAVIORS: dict[str, BehaviorKind] = {}


def behavior(
    name: str,
    *,
    goals: Goals | None = None,
    ask: Callable[[str, M.BehaviorRequest], Any] | None = None,
    answer: Callable[[Any, M.BehaviorRequest], tuple[bool, str, dict[str, Any]]] | None = None,
    hold_s: Callable[[M.BehaviorRequest], float] | None = None,
    until_contact: bool = False,
) -> BehaviorKind:
    """Add a behaviour to the table (and return it).

    Raises:
        ValueError: the name is taken, or not exactly one sort is given (``ask`` needs
            ``answer``).
    """
    if name in BEHAVIORS:
        raise ValueError(f"behaviour {name!r} is known already")
    sorts = [goals is not None, ask is not None, hold_s is not None]
    if sum(sorts) != 1 or (ask is None) != (answer is None):
        raise ValueError(f"behaviour {name!r}: give goals, ask with answer, or hold_s")
    if until_contact and goals is None:
        raise ValueError(f"behaviour {name!r}: until_contact is for a motion")
    BEHAVIORS[name] = kind = BehaviorKind(name, goals, ask, answer, hold_s, until_contact)
    return kind


def load_plugins(env: dict[str, str] | None = None) -> list[str]:
    """Import the modules named in ``$SYNDICATE_BEHAVIORS`` (each adds its behaviours);
    returns their names. A module that cannot be imported raises, naming the variable."""
    names = [n.strip() for n in (env or os.environ).get(ENV_VAR, "").split(",") if n.strip()]
    for name in names:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise ImportError(f"${ENV_VAR}: cannot import {name!r}: {exc}") from exc
    return names


# ------------------------------------------------------------------ motions


def _move_to(r: str, a: dict[str, float], text: dict[str, str]) -> list[M.Goal]:
    # Taxi-cab: translate with the heading held, then turn in place (each leg relative to
    # where the robot is when it starts: the blocks ask the world). A differential base
    # first turns to face along the line (the blocks leave that leg out for any other).
    return [
        M.Goal(0, r, "pose_face", x=a["x"], y=a["y"]),
        M.Goal(0, r, "pose_line", x=a["x"], y=a["y"]),
        M.Goal(0, r, "pose_rotate", theta=a["theta"]),
    ]


def _follow(r: str, a: dict[str, float], text: dict[str, str]) -> list[M.Goal]:
    return [
        M.Goal(
            0,
            r,
            text["mode"],
            dx=a.get("dx", 0.0),
            dy=a.get("dy", 0.0),
            angle=a.get("angle", 0.0),
            px=a.get("px", 0.0),
            py=a.get("py", 0.0),
            vmax=a["vmax"],
            amax=a["amax"],
            start_time=a["start_time"],
            group=text.get("group", ""),
        )
    ]


behavior("move_to", goals=_move_to)
behavior("translate", goals=lambda r, a, t: [M.Goal(0, r, "line", dx=a["dx"], dy=a["dy"])])
behavior(
    "move_until_contact",
    goals=lambda r, a, t: [M.Goal(0, r, "line", dx=a["dx"], dy=a["dy"], vmax=a.get("speed", 0.0))],
    until_contact=True,
)
behavior("rotate", goals=lambda r, a, t: [M.Goal(0, r, "rotate", angle=a["angle"])])
behavior(
    "rotate_about",
    goals=lambda r, a, t: [
        M.Goal(
            0,
            r,
            "rotate_about",
            px=a["px"],
            py=a["py"],
            angle=a["angle"],
            track=t.get("track", "plan"),
        )
    ],
)
behavior("follow", goals=_follow)
behavior("stop", goals=lambda r, a, t: [M.Goal(0, r, "stop")])

# ------------------------------------------------------------------ actions


def _released(r: S.ReleaseResult, req: M.BehaviorRequest) -> tuple[bool, str, dict[str, Any]]:
    if req.part and req.part not in r.released:
        return False, f"{req.robot} does not hold {req.part}", {}
    return True, "", {"part": ",".join(r.released)}


behavior(
    "grab",
    ask=lambda robot, req: S.GrabRequest(robot, req.part),
    answer=lambda r, req: (r.ok, r.reason, {"part": r.part}),
)
behavior("release", ask=lambda robot, req: S.ReleaseRequest(robot, req.part), answer=_released)
behavior(
    "lift",
    ask=lambda robot, req: S.LiftRequest(robot, bool(req.args["up"])),
    answer=lambda r, req: (r.ok, r.reason, {}),
)
behavior("hold", hold_s=lambda req: float(req.args["seconds"]))
