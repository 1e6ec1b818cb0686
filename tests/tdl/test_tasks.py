"""A defined task as its callers see it: its own signature, docstring and name."""

from __future__ import annotations

import inspect
import pydoc

from behaviors import group_rotate, move_to


def test_a_task_shows_its_own_signature_and_docstring() -> None:
    sig = inspect.signature(move_to)
    assert list(sig.parameters) == ["robot", "x", "y", "theta", "timeout"]
    assert sig.parameters["timeout"].default == 60.0
    assert inspect.getdoc(move_to).startswith("Straight to (x, y) with the heading held")
    assert move_to.__name__ == "move_to" and move_to.__module__ == "behaviors.tasks"
    assert "Straight to (x, y)" in pydoc.render_doc(move_to)
    assert list(inspect.signature(group_rotate).parameters)[:4] == ["robots", "px", "py", "angle"]
    # And a call is still a task call, spawned like any.
    call = move_to("r", 1.0, 2.0, 0.0)
    assert call.task is move_to and call.args == ("r", 1.0, 2.0, 0.0)
