"""Seeing a run: a scene built from the bus's messages, drawn live, recorded, replayed, rendered.

- :class:`Scene` (``scene.py``): the run's state from messages as JSON data;
- :func:`draw` (``draw.py``): the floor to scale and the task trees, with matplotlib;
- ``live.py``: the viewer process (``syndicate demo --view``);
- ``replay.py``: ``syndicate replay run.mcap`` (into the viewer, or onto the bus);
- ``render.py``: ``syndicate render run.mcap`` (PNG snapshots, GIF, Gantt, trajectories).

Recordings are MCAP (:mod:`ipc.mcap`), written by central.
"""

from syndicate.view.scene import PartView, RobotView, Scene, TaskView

__all__ = ["PartView", "RobotView", "Scene", "TaskView"]
