"""ipc: a message bus on ZeroMQ with the capabilities of CMU's IPC.

A central broker (:class:`Central`), modules that publish, subscribe and query
typed messages (:class:`Module`, :func:`message`), per-message queue lengths
and priorities, timers on a wall or simulated clock, presence, counts for
quiescence detection, and traffic recording. See ``docs/ipc.md``.
"""

from ipc.address import DEFAULT_ADDRESS, ENV_VAR, central_address
from ipc.auth import KEYS_ENV, make_keys
from ipc.clock import Clock, SimClock, WallClock, lockstep_clock
from ipc.errors import ConnectError, IpcError, MessageError, QueryError, QueryTimeout
from ipc.module import Envelope, Module, PendingQuery, quiescent
from ipc.permissions import Permissions, Subject
from ipc.protocol import ClockTick, Counts
from ipc.record import Record, Recorder, read_recording
from ipc.schema import Finite, MessageSpec, Range, lookup, message, registered, spec_of
from ipc.serve import run, serve
from ipc.timers import Timer


def __getattr__(name: str) -> type:  # PEP 562: central's broker only where it is used
    if name == "Central":
        from ipc.broker import Central

        globals()["Central"] = Central
        return Central
    if name == "RecordingProcess":
        from ipc.recorder import RecordingProcess

        globals()["RecordingProcess"] = RecordingProcess
        return RecordingProcess
    raise AttributeError(f"module 'ipc' has no attribute {name!r}")


__all__ = [
    "DEFAULT_ADDRESS",
    "ENV_VAR",
    "KEYS_ENV",
    "Central",
    "Clock",
    "ClockTick",
    "ConnectError",
    "Counts",
    "Envelope",
    "Finite",
    "IpcError",
    "MessageError",
    "MessageSpec",
    "Module",
    "PendingQuery",
    "Permissions",
    "QueryError",
    "QueryTimeout",
    "Range",
    "Record",
    "Recorder",
    "RecordingProcess",
    "SimClock",
    "Subject",
    "Timer",
    "WallClock",
    "central_address",
    "lockstep_clock",
    "lookup",
    "make_keys",
    "message",
    "quiescent",
    "read_recording",
    "registered",
    "run",
    "serve",
    "spec_of",
]
