"""The executive's messages on the bus, in one place.

Between agents (each sent to one agent, with ``publish(..., to=agent)``):

- :class:`SpawnTask`: allocate a task on the receiving agent (TDL's "allocate task"); a
  query, answered with :class:`SpawnAck`, and asked again while the agent is still
  setting up, so that a spawn is never lost to start-up timing.
- :class:`Signal`: from the spawning agent to the task's agent: ``enable`` an
  interval (its constraints are satisfied on the spawning side), ``terminate``,
  ``suspend``, ``unsuspend``.
- :class:`Report`: from the task's agent back: an interval ``event``, ``failed``
  (no handler on the task's side: the spawning side searches on, TDL's "find
  an exception handler"), ``error`` (the task could not be started), ``terminated``.

For viewers and logs: :class:`NodeEvent`, one per life-cycle event, when an
executive is made with ``publish_events=True``.
"""

from __future__ import annotations

import ipc


@ipc.message("tdl.SpawnTask")
class SpawnTask:
    ref: str  # "<spawning agent>/<stand-in node id>"
    task: str  # the task's registered name
    args: bytes  # msgpack [args, kwargs]
    label: str = ""
    suspended: bool = False


@ipc.message("tdl.SpawnAck")
class SpawnAck:
    """The reply to a SpawnTask query: the task is allocated (or an error was reported)."""

    ref: str


@ipc.message("tdl.Signal")
class Signal:
    ref: str
    what: str  # enable | terminate | suspend | unsuspend
    interval: int = 0


@ipc.message("tdl.Report")
class Report:
    ref: str
    what: str  # event | failed | error | terminated
    interval: int = 0
    point: int = 0
    result: bytes = b""  # msgpack of the task's result (execution completed)
    exception: str = ""  # failed: the exception's class name; error: the text
    data: bytes = b""  # failed: msgpack of the exception's fields


@ipc.message("tdl.NodeEvent")
class NodeEvent:
    agent: str
    node: int
    parent: int  # 0 for a root
    task: str
    label: str
    interval: str  # handling | expansion | execution | termination
    point: str  # enabled | active | completed | failed
    status: str
    time: float  # the executive's clock
