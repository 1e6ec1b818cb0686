"""A defined task as its callers see it: its own signature, docstring and name."""

from __future__ import annotations

import inspect
import pydoc

from tdl import command, goal


@command
def weigh(ctx, part: str, scale: float = 1.0, *, unit: str = "kg"):
    """Weigh ``part`` on the scale."""
    return part


@goal
def plain(ctx):
    pass


def test_a_task_shows_its_own_signature_and_docstring() -> None:
    sig = inspect.signature(weigh)
    assert list(sig.parameters) == ["part", "scale", "unit"]  # the context is not the caller's
    assert sig.parameters["scale"].default == 1.0
    assert sig.parameters["unit"].kind is inspect.Parameter.KEYWORD_ONLY
    assert inspect.getdoc(weigh) == "Weigh ``part`` on the scale."
    assert weigh.__name__ == "weigh" and weigh.__module__ == __name__
    assert "Weigh ``part`` on the scale." in pydoc.render_doc(weigh)
    assert list(inspect.signature(plain).parameters) == [] and plain.__doc__ is None
    # A call is still a task call, spawned like any.
    call = weigh("rib-1", 2.0)
    assert call.task is weigh and call.args == ("rib-1", 2.0)


def test_the_library_tasks_show_theirs() -> None:
    from behaviors import group_rotate, move_to  # what a user calls help() on

    assert list(inspect.signature(move_to).parameters) == ["robot", "x", "y", "theta", "timeout"]
    assert inspect.getdoc(move_to).startswith("Straight to (x, y) m with the heading held")
    assert list(inspect.signature(group_rotate).parameters)[:4] == ["robots", "px", "py", "angle"]
