"""A run's options, each declared once: its default, its help and its command-line form.

:class:`RunOptions` is what ``syndicate demo`` and ``syndicate run`` build from their
command line (:meth:`RunOptions.add_arguments`, :meth:`RunOptions.from_args`), what
:func:`syndicate.demo.run` and :func:`syndicate.run` take, and what the
:class:`~syndicate.launcher.Stack` of a run is made from (:meth:`RunOptions.stack_args`).
A new option is one field here.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from syndicate.launcher import PLACEMENTS


class OptionError(ValueError):
    """An option's value that cannot be taken (the message names the option)."""


def positive(kind: type, name: str) -> Callable[[str], Any]:
    """A command-line parser of a number > 0 of ``kind``, naming ``name`` when it is not."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return value

    return parse


def integer(name: str, low: int, high: int | None = None) -> Callable[[str], int]:
    """A command-line parser of a whole number from ``low`` to ``high``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{name} must be >= {low}, got {text!r}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"{name} must be <= {high}, got {text!r}")
        return value

    return parse


def _cpu(text: str) -> str:
    from ipc.child import cpu_choice_argument  # here: the command line starts light

    return cpu_choice_argument(text)


def _frame(text: str) -> tuple[float, float, float]:
    from syndicate.hybrid import parse_frame

    try:
        return parse_frame(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--real-frame: ")) from None


def _breakdown(text: str) -> tuple[str, float]:
    robot, _, t = text.partition("@")
    try:
        return robot, float(t)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ROBOT@SECONDS") from None


def _host(text: str) -> tuple[str, tuple[str, ...]]:
    group, eq, prefix = text.partition("=")
    if not eq or not prefix.strip():
        raise argparse.ArgumentTypeError(f"expected GROUP=PREFIX, got {text!r}")
    return group, tuple(shlex.split(prefix))


def _resolved(text: str) -> str:
    return str(Path(text).resolve()) if text else ""


def option(default: Any, flag: str = "", help: str = "", *, collect=None, **cli: Any) -> Any:
    """A field of :class:`RunOptions`: its default, and (``flag``) its command-line form:
    ``help``, argparse's keywords (``type``, ``choices``, ``action``, ``metavar``), and
    ``collect``, what makes the parsed value the field's (a list of pairs a dict...)."""
    meta = {"flag": flag, "help": help, "collect": collect, "cli": cli}
    if isinstance(default, (dict, list)):
        return field(default_factory=lambda: type(default)(default), metadata=meta)
    return field(default=default, metadata=meta)


PATHS = ("report", "world", "record", "view_frames")


@dataclass(frozen=True)
class RunOptions:
    """How a run goes. Units are in the help texts; paths are made absolute."""

    mode: str = option(
        "lockstep",
        "--mode",
        "the clock: lockstep (deterministic, fast) or realtime",
        choices=("lockstep", "realtime"),
    )
    placement: str = option(
        "separate",
        "--placement",
        "separate: the paper's 23 processes; per-robot: one process per robot; one: "
        "everything in one process; cores: the fleet shared among a process a CPU, each "
        "bound to its own (the first one's process)",
        choices=PLACEMENTS,
    )
    pose_rate: float = option(
        50.0, "--pose-rate", "realtime: poses per second (Hz)", type=positive(float, "--pose-rate")
    )
    seed: int | None = option(
        1,
        "--seed",
        "where the parts lie in the depot, off their slots by up to 3 mm and 0.2 deg (the "
        "same seed, the same run; default 1)",
        type=integer("--seed", 0),
    )
    report: str = option("", "--report", "also save the run report as JSON", metavar="FILE")
    control_fifo: int = option(
        0,
        "--control-fifo",
        "realtime: run a pose's path (central, the simulator, the controllers) under the "
        "real-time policy SCHED_FIFO at PRIORITY, 1-99, where permitted (root or "
        "CAP_SYS_NICE); default 0: not",
        type=integer("--control-fifo", 0, 99),
        metavar="PRIORITY",
    )
    cpu: str = option(
        "auto",
        "--cpu",
        "the one-process placement's CPU: auto (default: in lockstep, bound to the CPU it "
        "starts on, about two fifths less time here), none (free), or a CPU's index (bound "
        "there, e.g. two runs side by side)",
        type=_cpu,
        metavar="CPU",
    )
    world: str = option(
        "",
        "--world",
        "a world of your own: a folder with any of wing_ladder.json, factory.json, "
        "roster.json (a missing file is the default one)",
        metavar="DIR",
    )
    real: tuple[str, ...] = option(
        (),
        "--real",
        "play ROBOT's role with a physical-robot stand-in named REAL, from STEP on (default: "
        "--real-from); repeatable",
        action="append",
        metavar="ROBOT=REAL[@STEP]",
        collect=tuple,
    )
    real_from: str = option(
        "",
        "--real-from",
        'switch to the real robot at this step, e.g. "post attachment" (default: from the start)',
        metavar="STEP",
    )
    real_kind: str = option(
        "omni",
        "--real-kind",
        "the stand-ins' bases: omni, or diff-drive (a differential drive: it moves along its "
        "heading only, and the role it plays is planned so)",
        choices=("omni", "diff-drive"),
    )
    real_frame: tuple[float, float, float] = option(
        (5.0, -3.0, 30.0),
        "--real-frame",
        "the stand-in's odometry frame in the station's (m, m, deg; default 5,-3,30)",
        type=_frame,
        metavar="X,Y,DEG",
    )
    check: bool = option(
        True,
        "--no-check",
        "start even if the pre-run check finds that the world's layout cannot work",
        action="store_false",
    )
    record: str = option(
        "",
        "--record",
        "record all bus traffic in MCAP (Foxglove, mcap)",
        metavar="FILE.mcap",
    )
    view: bool = option(False, "--view", "open the live viewer", action="store_true")
    view_frames: str = option(
        "syndicate-view",
        "--view-frames",
        "where a viewer without a display writes its frames",
        metavar="DIR",
    )
    central: str = option(
        "",
        "--central",
        "central's address (default: a Unix socket in the run's folder); for other hosts, "
        "tcp://IP:PORT on an address they reach (with --curve)",
        metavar="ADDRESS",
    )
    hosts: dict[str, tuple[str, ...]] = option(  # noqa: RUF009 - a default_factory
        {},
        "--host",
        "run a group of processes (central, system, robots) under a command prefix, e.g. "
        "robots='ip netns exec ns-robots' or robots='ssh robot1' (docs/reliability.md)",
        action="append",
        type=_host,
        metavar="GROUP=PREFIX",
        collect=dict,
    )
    curve: bool = option(
        False,
        "--curve",
        "CURVE on the bus: a key for every process, central lets in only those",
        action="store_true",
    )
    ladders: int = option(
        0,
        "--ladders",
        "N copies of the world's ladder, each at a station of its own (a generated site)",
        type=positive(int, "--ladders"),
        metavar="N",
    )
    planner: bool | None = option(
        None,
        "--planner",
        "the planning layer hands the leader the steps (default: on a site of several "
        "ladders); --no-planner: the leader runs each cell's own tree",
        action=argparse.BooleanOptionalAction,
    )
    breakdowns: dict[str, float] = option(  # noqa: RUF009 - a default_factory
        {},
        "--break",
        "that robot breaks down at that simulated time (per-robot or one placement: the "
        "robot runs as a process of its own); the planner re-plans",
        action="append",
        type=_breakdown,
        metavar="ROBOT@SECONDS",
        collect=dict,
    )
    detail: str = option(
        "full",
        "--detail",
        "how much the planner names: every robot, only robots from other cells, none",
        choices=("full", "partial", "minimal"),
    )
    # Not on the command line: ``syndicate run TREE.py --task T`` sets the tree, and a
    # caller of the library the rest.
    tree: str = option("")  # a user's task tree, FILE.py[:TASK], run instead of the assembly
    timeout: float = option(1800.0)  # wall s: no report by then is a failure

    def __post_init__(self) -> None:
        for name in PATHS:  # absolute: the run's processes start in a folder of their own
            object.__setattr__(self, name, _resolved(str(getattr(self, name))))
        if self.record and not self.record.endswith(".mcap"):
            raise OptionError(f"--record: {Path(self.record).name!r} must end in .mcap")
        for name in ("mode", "placement", "detail"):
            choices = self.__dataclass_fields__[name].metadata["cli"]["choices"]
            if getattr(self, name) not in choices:
                got = getattr(self, name)
                raise OptionError(f"{name}: {got!r} is not one of {', '.join(choices)}")

    @classmethod
    def add_arguments(cls, ap: argparse.ArgumentParser, only: tuple[str, ...] = ()) -> None:
        """Declare the options (``only``: these fields) on a command line."""
        for f in dataclasses.fields(cls):
            meta = f.metadata
            if not meta["flag"] or (only and f.name not in only):
                continue
            kw = dict(meta["cli"])
            if kw.get("action") == "append":
                kw["default"] = []
            elif kw.get("action") not in ("store_true", "store_false"):
                kw["default"] = f.default if f.default is not dataclasses.MISSING else None
            ap.add_argument(meta["flag"], dest=f.name, help=meta["help"], **kw)

    @classmethod
    def from_args(cls, args: argparse.Namespace, **more: Any) -> RunOptions:
        """The options of a parsed command line (``more``: fields it does not declare).

        Raises:
            OptionError: a value that cannot be taken, named.
        """
        values = dict(more)
        for f in dataclasses.fields(cls):
            if not f.metadata["flag"] or not hasattr(args, f.name):
                continue
            v = getattr(args, f.name)
            collect = f.metadata["collect"]
            values[f.name] = collect(v) if collect is not None and v is not None else v
        return cls(**values)

    def replace(self, **changes: Any) -> RunOptions:
        """These options with ``changes``."""
        return dataclasses.replace(self, **changes)

    def view_args(self) -> tuple[str, ...] | None:
        """The live viewer's arguments, or None when it is not to open."""
        return ("--frames", self.view_frames) if self.view else None
