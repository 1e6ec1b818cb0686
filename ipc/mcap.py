"""Recording bus traffic in MCAP, the log format robotics tools read (Foxglove, ``mcap``).

Central writes it when its recording file ends in ``.mcap``
(``python -m ipc.central --record run.mcap``). Each message name is a
channel (topic ``sim.Poses``, ``beh.Request``...) with a JSON Schema generated
from the message's declaration (:func:`json_schema`), and every message is
JSON: its fields, plus what the bus knows about it under reserved keys:

- ``_kind``: ``pub``, ``query``, ``resp`` or ``error``;
- ``_sender`` and ``_receivers``: module names;
- ``_sim_time``: the sender's simulated time (s; absent on a wall clock);
- ``_sent_at``: the sender's wall clock (s since the epoch);
- ``_query_id``: pairs a query with its response.

Presence (modules connecting, disconnecting) is the channel ``ipc.presence``.
A message whose type central does not know (its module was not imported:
``--types``) is still recorded, as ``{"_fields": [...]}``.

The log time of a record is central's wall clock when it routed it (ns), or,
with ``log_time="sim"`` (the launcher's choice in lockstep), the simulated
time: the latest any message's header carried, so that a 720 s assembly
reads as 720 s in a player. :func:`read_mcap` gives the records back, in order.

Annotators (:class:`Annotator`) add channels of their own, derived from what
is recorded: ``syndicate.view.foxglove`` writes Foxglove's well-known schemas
from the simulator's and the leader's messages, so that Foxglove shows the run
with no set-up (``python -m ipc.central --annotate MODULE:FACTORY``).
"""

from __future__ import annotations

import base64
import dataclasses
import enum
import json
import time
import types
import typing
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import msgpack
from mcap.reader import make_reader
from mcap.writer import Writer

from ipc.errors import MessageError
from ipc.protocol import HEADER
from ipc.schema import lookup, spec_of

CHUNK_BYTES = 64 * 1024  # the recorder's chunks: small, so that a crash loses little
FLUSH_S = 1.0  # s: the recorder flushes its file at least this often
PRESENCE = "ipc.presence"
_META = {
    "_kind": {"type": "string", "enum": ["pub", "query", "resp", "error"]},
    "_sender": {"type": "string"},
    "_receivers": {"type": "array", "items": {"type": "string"}},
    "_sim_time": {"type": "number"},
    "_sent_at": {"type": "number"},
    "_query_id": {"type": "integer"},
}


def _type_schema(tp: Any) -> dict[str, Any]:
    if tp is Any:
        return {}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if tp is bytes:
        return {"type": "string", "contentEncoding": "base64"}
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return {"enum": [m.value for m in tp]}
    if isinstance(tp, type) and hasattr(tp, "__ipc__"):
        return _object_schema(tp)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        (inner,) = [a for a in args if a is not type(None)]
        return {"anyOf": [_type_schema(inner), {"type": "null"}]}
    if origin in (list, tuple) and (origin is list or args[-1] is Ellipsis):
        return {"type": "array", "items": _type_schema(args[0])}
    if origin is tuple:
        return {"type": "array", "prefixItems": [_type_schema(a) for a in args]}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type_schema(args[1])}
    raise TypeError(f"no JSON Schema for {tp!r}")


def _object_schema(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    props = {f.name: _type_schema(hints[f.name]) for f in dataclasses.fields(cls)}
    return {"type": "object", "properties": props, "required": list(props)}


def json_schema(cls: type) -> dict[str, Any]:
    """The JSON Schema of a message type's records (its fields and the bus's ``_`` keys)."""
    schema = _object_schema(cls)
    schema["title"] = spec_of(cls).name
    schema["properties"].update(_META)
    return schema


def to_json(value: Any) -> Any:
    """A message (or any value of its fields) as JSON data: objects, lists, numbers, text."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_json(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, bytes):
        return base64.b64encode(value).decode()
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, dict):
        return {k: to_json(v) for k, v in value.items()}
    return value


def _from(tp: Any, value: Any) -> Any:
    if value is None or tp is Any:
        return value
    if tp is bytes:
        return base64.b64decode(value)
    if tp is float:
        return float(value)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tp(value)
    if isinstance(tp, type) and hasattr(tp, "__ipc__"):
        return from_json(tp, value)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        (inner,) = [a for a in args if a is not type(None)]
        return _from(inner, value)
    if origin is list:
        return [_from(args[0], v) for v in value]
    if origin is tuple:
        if args[-1] is Ellipsis:
            return tuple(_from(args[0], v) for v in value)
        return tuple(_from(a, v) for a, v in zip(args, value))
    if origin is dict:
        return {k: _from(args[1], v) for k, v in value.items()}
    return value


def from_json(cls: type, data: dict[str, Any]) -> Any:
    """The message of type ``cls`` that :func:`to_json` made ``data`` of (``_`` keys ignored).

    Raises:
        MessageError: a field is missing or of the wrong kind.
    """
    hints = typing.get_type_hints(cls)
    try:
        obj = cls(**{f.name: _from(hints[f.name], data[f.name]) for f in dataclasses.fields(cls)})
        spec_of(cls).encode(obj)  # checked as on the bus
    except (KeyError, TypeError, ValueError) as exc:
        raise MessageError(f"{spec_of(cls).name}: cannot rebuild from JSON ({exc})") from None
    return obj


RECORDING_METADATA = "syndicate.recording"  # the metadata record a closed recording holds


@dataclass(frozen=True, slots=True)
class Extra:
    """A message an annotator adds to the recording: on ``topic``, with ``schema`` (a JSON
    Schema whose ``title`` names it, registered once per title) and ``data``."""

    topic: str
    schema: dict[str, Any]
    data: dict[str, Any]


class Annotator(Protocol):
    """Derives messages of its own from what is recorded (see :class:`Extra`)."""

    def annotate(self, topic: str, data: dict[str, Any], log_time_ns: int) -> Iterable[Extra]:
        """What to add after the record ``data`` on ``topic`` (logged at ``log_time_ns``)."""
        ...


class McapRecorder:
    """Writes central's events to an MCAP file: an :class:`ipc.record.Recorder`.

    Args:
        path: the file (replaced).
        log_time: ``"wall"`` (central's clock when it routed the record) or ``"sim"``
            (the latest simulated time any header carried, from 0: for lockstep runs).
        annotators: each is shown every record and may add messages of its own.
    """

    def __init__(
        self, path: str | Path, log_time: str = "wall", annotators: Sequence[Annotator] = ()
    ) -> None:
        if log_time not in ("wall", "sim"):
            raise ValueError(f"log_time: expected 'wall' or 'sim', got {log_time!r}")
        self.sim_log_time = log_time == "sim"
        self._sim_ns = 0  # the latest simulated time seen (ns)
        self.annotators = list(annotators)
        self._schemas: dict[str, int] = {}
        self.path = Path(path)
        self._file = self.path.open("wb")
        # Small chunks, flushed to the file at least every second: a crash of central
        # loses at most the chunk under way (about a second of a demo's traffic).
        self._writer = Writer(self._file, chunk_size=CHUNK_BYTES)
        self._flushed = time.monotonic()
        self._writer.start(profile="", library="syndicate-ipc")
        self._channels: dict[str, int] = {}
        self.count = 0
        self.dropped = 0  # what its owner handed it and it did not write (a clean run: 0)
        self.error = ""  # it raises rather than fail quietly

    def _channel(self, topic: str, cls: type | None) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            if topic == PRESENCE:
                schema: dict[str, Any] = {
                    "title": PRESENCE,
                    "type": "object",
                    "properties": {"kind": {"type": "string"}, "module": {"type": "string"}},
                }
            elif cls is not None:
                schema = json_schema(cls)
            else:
                schema = {"title": topic, "type": "object", "properties": dict(_META)}
                schema["properties"]["_fields"] = {"type": "array"}
            cid = self._register(topic, schema)
        return cid

    def _register(self, topic: str, schema: dict[str, Any]) -> int:
        """A channel for ``topic`` with ``schema`` (each schema title registered once)."""
        title = schema["title"]
        sid = self._schemas.get(title)
        if sid is None:
            sid = self._schemas[title] = self._writer.register_schema(
                name=title, encoding="jsonschema", data=json.dumps(schema).encode()
            )
        cid = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self._channels[topic] = cid
        return cid

    @property
    def written(self) -> int:
        return self.count

    @property
    def lost(self) -> int:
        return self.dropped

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
        """Record one event; ``at``: the wall time central routed it (default: now)."""
        if self.sim_log_time:
            now = self._sim_ns
        else:
            now = time.time_ns() if at is None else round(at * 1e9)
        if kind in ("connect", "disconnect"):
            data: dict[str, Any] = {"kind": kind, "module": sender}
            topic = PRESENCE
            cls = None
        else:
            cls = lookup(topic)
            try:
                data = to_json(spec_of(cls).decode(payload)) if cls is not None else None
            except Exception:  # a bad payload is still recorded, raw
                data, cls = None, None
            if data is None:
                fields = msgpack.unpackb(payload, raw=False) if payload else []
                data = {"_fields": to_json(fields)}
            data["_kind"], data["_sender"], data["_receivers"] = kind, sender, receivers
            if len(header) == HEADER.size:
                _, sent_at, qid, sim = HEADER.unpack(header)
                data["_sent_at"], data["_query_id"] = sent_at, qid
                if sim >= 0:
                    data["_sim_time"] = sim
                    if self.sim_log_time and sim * 1e9 > self._sim_ns:
                        now = self._sim_ns = round(sim * 1e9)
        self._add(self._channel(topic, cls), now, data)
        for annotator in self.annotators:
            for extra in annotator.annotate(topic, data, now):
                self._add(self._extra_channel(extra), now, extra.data)
        if time.monotonic() - self._flushed >= FLUSH_S:
            self._file.flush()
            self._flushed = time.monotonic()

    def _add(self, channel: int, log_time: int, data: dict[str, Any]) -> None:
        self._writer.add_message(
            channel_id=channel,
            log_time=log_time,
            publish_time=log_time,
            data=json.dumps(data).encode(),
            sequence=self.count & 0xFFFFFFFF,
        )
        self.count += 1

    def _extra_channel(self, extra: Extra) -> int:
        cid = self._channels.get(extra.topic)
        return cid if cid is not None else self._register(extra.topic, extra.schema)

    def close(self) -> None:
        """Write the file's summary and footer, after a metadata record named
        ``RECORDING_METADATA`` that says what the file holds (``messages``, and ``dropped``:
        what was handed to this recorder and not written, which a clean close leaves 0)."""
        if not self._file.closed:
            self._writer.add_metadata(
                RECORDING_METADATA, {"messages": str(self.count), "dropped": str(self.dropped)}
            )
            self._writer.finish()
            self._file.close()


def load_annotator(spec: str) -> Annotator:
    """``MODULE:NAME``: import MODULE and call NAME (a class or factory) with no arguments.

    Raises:
        ValueError: the spec is malformed, or the module or name cannot be found.
    """
    import importlib

    module, colon, name = spec.partition(":")
    if not colon or not module or not name:
        raise ValueError(f"expected MODULE:NAME, got {spec!r}")
    try:
        factory = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"{spec}: {exc}") from None
    return factory()


@dataclass(frozen=True, slots=True)
class McapRecord:
    """One record of an MCAP recording."""

    topic: str  # the message name, or PRESENCE
    log_time: float  # s since the epoch (central's clock)
    data: dict[str, Any]

    @property
    def sim_time(self) -> float | None:
        return self.data.get("_sim_time")


def read_mcap(
    path: str | Path, on_truncated: Callable[[int, str], None] | None = None
) -> Iterator[McapRecord]:
    """Every record of an MCAP recording, in log-time order.

    A file cut short (central killed while recording: no summary, a last chunk half
    written) is read record by record up to its last complete chunk; ``on_truncated``
    is then told how many messages were recovered and why the rest was not.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file is not an MCAP recording of JSON messages.
    """
    path = Path(path)
    try:
        records = list(_read_indexed(path))
    except ValueError:
        raise
    except Exception as exc:  # the mcap library raises its own error types
        records, why = _read_stream(path)
        if not records:
            raise ValueError(f"{path}: not a readable MCAP file ({exc})") from None
        if on_truncated is not None:
            on_truncated(len(records), why or str(exc))
    yield from records


def _read_indexed(path: Path) -> Iterator[McapRecord]:
    with path.open("rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            yield _record(path, channel, message)


def _record(path: Path, channel: Any, message: Any) -> McapRecord:
    if channel.message_encoding != "json":
        raise ValueError(
            f"{path}: channel {channel.topic} is {channel.message_encoding!r}, not json"
        )
    return McapRecord(channel.topic, message.log_time / 1e9, json.loads(message.data))


def _read_stream(path: Path) -> tuple[list[McapRecord], str]:
    """What a truncated file holds, record by record, until the first record that fails."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    channels: dict[int, Any] = {}
    out: list[McapRecord] = []
    why = ""
    with path.open("rb") as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    out.append(_record(path, channels[rec.channel_id], rec))
        except ValueError:
            raise
        except Exception as exc:  # where the file was cut
            why = f"cut short: {exc}"
    out.sort(key=lambda r: r.log_time)
    return out, why


@dataclass(frozen=True)
class McapSummary:
    """What an MCAP recording holds: ``complete`` when its summary and footer are written
    (any MCAP reader opens it at once); ``span_s`` from the first message's log time to the
    last's; ``why`` says what is wrong with one that is not complete."""

    messages: int
    start_s: float
    end_s: float
    complete: bool
    why: str = ""
    dropped: int | None = None  # what its metadata says was dropped (None: it says nothing)

    @property
    def span_s(self) -> float:
        return max(0.0, self.end_s - self.start_s)


def summarize(path: str | Path) -> McapSummary:
    """The :class:`McapSummary` of a recording: from its summary section when it has one,
    else from its records as far as they can be read (a file cut short).

    Raises:
        FileNotFoundError: no such file.
        ValueError: not an MCAP recording at all.
    """
    path = Path(path)
    dropped = None
    with path.open("rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
            for meta in reader.iter_metadata() if summary is not None else ():
                if meta.name == RECORDING_METADATA:
                    dropped = int(meta.metadata.get("dropped", 0))
        except Exception:  # the mcap library raises its own error types: cut short
            summary = None
    if summary is not None and summary.statistics is not None:
        st = summary.statistics
        return McapSummary(
            st.message_count,
            st.message_start_time / 1e9,
            st.message_end_time / 1e9,
            True,
            dropped=dropped,
        )
    cut: list[str] = []
    records = list(read_mcap(path, on_truncated=lambda n, why: cut.append(why)))
    times = [r.log_time for r in records]
    return McapSummary(
        len(records),
        min(times, default=0.0),
        max(times, default=0.0),
        False,
        cut[0] if cut else "no summary written",
    )
