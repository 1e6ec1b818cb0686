"""syndicate: the multi-robot system (robots, world, leader, assembly, launcher, CLI).

The names a user starts with, importable from here (each loaded when first used, so
that ``import syndicate`` stays light for the robots' processes):

- :func:`run`: one call runs the wing-ladder demo or a task tree of your own against a
  world, as the whole stack of processes, and returns the run report (a dict).
- :class:`Stack`: the processes of a run under your own control (your module on the
  bus, your own tree, :meth:`Stack.run`, :meth:`Stack.world`).
- :func:`load_world`, :func:`load_site`: the world files (ladder, factory, roster),
  validated; :func:`check_world`: whether a world's layout can work.

The command line is ``syndicate`` (or ``python -m syndicate``); see the README.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# name -> the module that defines it (imported on first use: PEP 562).
_LAZY = {
    "Stack": "syndicate.launcher",
    "load_world": "syndicate.world",
    "load_site": "syndicate.site",
    "check_world": "syndicate.precheck",
    "run": "syndicate.runner",
    "RunFailed": "syndicate.runner",
    "RunOptions": "syndicate.options",
}

__all__ = [
    "RunFailed",
    "RunOptions",
    "Stack",
    "__version__",
    "check_world",
    "load_site",
    "load_world",
    "run",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'syndicate' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
