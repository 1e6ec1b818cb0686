"""One call for a whole run: :func:`run` (``syndicate.run``), the library's ``syndicate run``."""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path
from typing import Any


class RunFailed(RuntimeError):
    """A run that could not start (the world or the tree was refused) or left no report.

    ``code`` is the exit code ``syndicate run`` would give; ``output`` what it printed."""

    def __init__(self, message: str, code: int, output: str) -> None:
        super().__init__(message)
        self.code, self.output = code, output


def run(
    tree: str | Path | None = None,
    world: str | Path = "",
    *,
    task: str = "main",
    quiet: bool = True,
    options: Any = None,
    **changes: Any,
) -> dict[str, Any]:
    """Run a task tree of your own (``tree``: a ``.py`` file whose root task is ``task``)
    or, with no tree, the wing-ladder assembly, against ``world`` (a folder of your own;
    default: the shipped world), as the whole stack of processes; returns the run report
    (docs/assembly.md: ``ok``, ``sim_seconds``, ``collisions``, ``robots``...).

    ``options``: a :class:`syndicate.options.RunOptions`; ``changes``: its fields
    (``mode``, ``placement``, ``record``, ``seed``...), over it. ``quiet=False`` prints the
    progress display as the CLI does.

    A run that completes but fails (the tree failed, something collided) returns its
    report with ``ok`` false.

    Raises:
        RunFailed: the world or the tree was refused before anything started, or the run
            left no report (its output is on the exception).
    """
    from syndicate import demo

    out, err = io.StringIO(), io.StringIO()
    with (
        tempfile.TemporaryDirectory(prefix="syndicate-run-") as tmp,
        contextlib.redirect_stderr(err if quiet else _Tee(err, sys.stderr)),
    ):
        report = Path(tmp) / "report.json"
        spec = f"{Path(tree).resolve()}:{task}" if tree is not None else ""
        code = demo.run(
            options,
            world=str(world),
            tree=spec,
            report=str(report),
            out=out if quiet else _Tee(out, sys.stdout),
            **changes,
        )
        if not report.exists():
            said = (err.getvalue().strip() or out.getvalue().strip()).splitlines()
            why = said[-1].removeprefix("syndicate: ") if said else "no output"
            raise RunFailed(f"{why} (exit {code})", code, out.getvalue() + err.getvalue())
        return json.loads(report.read_text())


class _Tee(io.TextIOBase):
    """Writes to the console and keeps a copy."""

    def __init__(self, keep: io.StringIO, console: Any) -> None:
        self.keep, self.console = keep, console

    def write(self, text: str) -> int:
        self.keep.write(text)
        return self.console.write(text)

    def flush(self) -> None:
        self.console.flush()
