"""Recording of bus traffic: every data message and presence event, with timestamps.

File format (``.ipclog``): the magic line ``SYNDICATE-IPC-LOG 1\\n``, then one
msgpack array per event: ``[time, kind, sender, topic, receivers, header,
payload]``, where ``time`` is central's wall clock (seconds since the epoch),
``kind`` one of ``pub``, ``query``, ``resp``, ``error``, ``connect``,
``disconnect``, and ``header``/``payload`` the message's own bytes. Read it
with :func:`read_recording`.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import msgpack

from ipc.protocol import HEADER
from ipc.schema import lookup, spec_of

MAGIC = b"SYNDICATE-IPC-LOG 1\n"


@runtime_checkable
class Recorder(Protocol):
    """What central records its traffic with (``Central(record=...)``): the ``.ipclog``
    writer here, :class:`ipc.mcap.McapRecorder`, :class:`ipc.recorder.RecordingProcess`
    (either of those in a process of its own), or one of the user's.

    ``write`` is called once per event, in the order central routed them, ``at`` the wall
    time it routed each (s); ``close`` once, at the end. After the close, ``written``
    says how many events the file holds, ``lost`` how many were handed and are not in it,
    ``error`` why the recording failed ("" if it did not)."""

    def write(
        self,
        kind: str,
        sender: str,
        topic: str,
        receivers: list[str],
        header: bytes = b"",
        payload: bytes = b"",
        at: float | None = None,
    ) -> None: ...

    def close(self) -> None: ...

    @property
    def written(self) -> int: ...

    @property
    def lost(self) -> int: ...

    @property
    def error(self) -> str: ...


class IpcLogRecorder:
    """Appends events to an ``.ipclog`` recording file (buffered; flushed on close): a
    :class:`Recorder`."""

    lost = 0  # what it is handed it writes
    error = ""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = self.path.open("wb")
        self._file.write(MAGIC)
        self._packer = msgpack.Packer(use_bin_type=True)
        self.count = 0

    @property
    def written(self) -> int:
        return self.count

    def write(
        self,
        kind: str,
        sender: str,
        topic: str,
        receivers: list[str],
        header: bytes = b"",
        payload: bytes = b"",
        at: float | None = None,
    ) -> None:
        """Append one event; ``at``: the wall time it happened (default: now)."""
        when = time.time() if at is None else at
        self._file.write(self._packer.pack([when, kind, sender, topic, receivers, header, payload]))
        self.count += 1

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def open_recorder(
    path: str | Path, *, log_time: str = "wall", annotate: Sequence[str] = ()
) -> Recorder:
    """A recorder for ``path``: MCAP if it ends in ``.mcap`` (with its log times and its
    annotators, ``MODULE:NAME``: :class:`ipc.mcap.McapRecorder`), else the ``.ipclog``
    format. The message types it should name must be imported first.

    Raises:
        ValueError: a bad argument, named (``--annotate``, ``--log-time``).
    """
    if str(path).endswith(".mcap"):
        from ipc.mcap import McapRecorder, load_annotator  # only where MCAP is asked for

        annotators = []
        for spec in annotate:
            try:
                annotators.append(load_annotator(spec))
            except ValueError as exc:
                raise ValueError(f"--annotate: {exc}") from None
        return McapRecorder(path, log_time=log_time, annotators=annotators)
    if annotate or log_time != "wall":
        raise ValueError("--annotate and --log-time need an MCAP recording (FILE.mcap)")
    return IpcLogRecorder(path)


@dataclass(slots=True)
class Record:
    """One recorded event."""

    time: float
    kind: str
    sender: str
    topic: str
    receivers: list[str]
    header: bytes
    payload: bytes

    @property
    def seq(self) -> int | None:
        return HEADER.unpack(self.header)[0] if len(self.header) == HEADER.size else None

    @property
    def sent_at(self) -> float | None:
        return HEADER.unpack(self.header)[1] if len(self.header) == HEADER.size else None

    @property
    def sim_time(self) -> float | None:
        """The sender's simulated time (None: it runs on the wall clock)."""
        if len(self.header) != HEADER.size:
            return None
        sim = HEADER.unpack(self.header)[3]
        return sim if sim >= 0 else None

    def message(self) -> Any:
        """Decode the payload with the declared message type (None if the type is unknown here)."""
        cls = lookup(self.topic)
        return spec_of(cls).decode(self.payload) if cls is not None and self.payload else None


def read_recording(path: str | Path) -> Iterator[Record]:
    """Iterate over the events of a recording.

    Raises:
        ValueError: the file is not a recording (the message names the file).
    """
    with Path(path).open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise ValueError(f"{path}: not a bus recording (no {MAGIC!r} header)")
        for row in msgpack.Unpacker(f, raw=False):
            yield Record(*row)
