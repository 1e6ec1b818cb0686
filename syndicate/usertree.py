"""A user's own task tree, run by the leader: ``syndicate run TREE.py``.

The convention: ``TREE.py`` is a Python file that defines TDL tasks; its root
is the task named ``main`` (a goal or a command taking no arguments), or the
one named by ``--task``. Every process of the run imports the file (under
one module name, :data:`MODULE`), so the tasks it defines can be spawned on
the robots' executives (``on=ROBOT``) as well as run by the leader. A tree
reaches the leader's view of the world (the fleet table, the layout, the
traffic manager) through :func:`syndicate.state.leader`.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from tdl.tasks import TaskCall, TaskDef

TREE_ENV = "SYNDICATE_TREE"  # the launcher sets it for every child: FILE.py[:TASK]
MODULE = "syndicate_user_tree"


class TreeError(ValueError):
    """The tree file cannot be used: missing, failing to import, or without its root."""


def split(spec: str) -> tuple[Path, str]:
    """``FILE.py`` or ``FILE.py:TASK`` as (path, task name; ``main`` by default)."""
    path, _, task = spec.partition(":") if spec.count(":") == 1 else (spec, "", "")
    return Path(path), task or "main"


def load(spec: str) -> ModuleType:
    """Import the tree's file (once per process).

    Raises:
        TreeError: no such file, not a .py file, or it fails to import.
    """
    path, _ = split(spec)
    if MODULE in sys.modules:
        return sys.modules[MODULE]
    if path.suffix != ".py" or not path.is_file():
        raise TreeError(f"{path}: not a Python file (a task tree is a .py file)")
    loader_spec = importlib.util.spec_from_file_location(MODULE, path)
    assert loader_spec is not None and loader_spec.loader is not None
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[MODULE] = module
    try:
        loader_spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[MODULE]
        raise TreeError(f"{path}: failed to import: {type(exc).__name__}: {exc}") from exc
    return module


def root(spec: str) -> TaskCall:
    """The tree's root task, called with no arguments.

    Raises:
        TreeError: the file has no such task, or it is not a TDL task.
    """
    path, name = split(spec)
    module = load(spec)
    task = getattr(module, name, None)
    if task is None:
        tasks = sorted(n for n, v in vars(module).items() if isinstance(v, TaskDef))
        raise TreeError(
            f"{path}: no task named {name!r} (its tasks: {', '.join(tasks) or 'none'}; "
            "the root is 'main' unless --task names another)"
        )
    if not isinstance(task, TaskDef):
        raise TreeError(f"{path}: {name!r} is not a TDL task (decorate it with @goal or @command)")
    return task()


def load_from_env() -> None:
    """In a child of the launcher: import the tree named by :data:`TREE_ENV`, if any."""
    spec = os.environ.get(TREE_ENV)
    if spec:
        load(spec)
