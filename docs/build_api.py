"""Build the API reference from the docstrings: ``python docs/build_api.py [OUT]``.

Every module of the five packages (ipc, tdl, behaviors, simulator, syndicate) gets a
page, written as HTML by pdoc into OUT (default ``docs/api``; open ``index.html``).
``tests/test_docs.py`` builds it, so that it cannot rot.
"""

from __future__ import annotations

import contextlib
import pkgutil
import sys
import warnings
from pathlib import Path

PACKAGES = ("ipc", "tdl", "behaviors", "simulator", "syndicate")


def modules() -> list[str]:
    """Every module of the packages, by name (``__main__`` modules left out)."""
    import importlib

    names = []
    for package in PACKAGES:
        pkg = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
            if not info.name.endswith("__main__"):
                names.append(info.name)
    return names


def build(out: str | Path = "docs/api") -> list[str]:
    """Write the reference into ``out``; returns the warnings pdoc gave (none expected)."""
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="restructuredtext")  # our docstrings' :class: roles
    # matplotlib (the planner's Gantt chart) builds its font cache with fc-list the
    # first time it is imported; pdoc forbids subprocesses during its imports and says
    # so. Import it here first, so a fresh machine's first build is as quiet as later.
    with contextlib.suppress(ImportError):
        import matplotlib.font_manager  # noqa: F401
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*modules(), output_directory=Path(out))
    # A package whose __all__ names a submodule (ipc.serve, tdl.retry) brings its page
    # along; listed again, pdoc says so: the same page, not a problem.
    return [str(w.message) for w in caught if "has already been added" not in str(w.message)]


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    target = sys.argv[1] if len(sys.argv) > 1 else "docs/api"
    said = build(target)
    for text in said:
        print(f"warning: {text}", file=sys.stderr)
    print(f"API reference: {Path(target).resolve() / 'index.html'} ({len(modules())} modules)")
