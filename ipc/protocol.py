"""The bus protocol in one place: endpoints, frames, the message header, the bus's own messages.

Transport. Central listens on one ZeroMQ ROUTER socket at its address;
each module connects one DEALER whose routing id is its 16-byte identity
(random, never told to anyone else: central delivers each frame to its one
receiver, so no module sees another's), and its heartbeat thread a second
DEALER whose routing id is the identity plus ``b"b"`` (:func:`beat_id`). The
routing id is bound to the connection by ZeroMQ (a second connection with
one in use is refused), and central drops any frame whose identity field is
not its connection's: that is what binds a module's name to its connection.
Every frame is one ZeroMQ frame (multipart costs pyzmq about a microsecond a
part); the ROUTER's routing-id part is ZeroMQ's own.

Frames, module -> central: ``kind (1) + identity (16) + body``; central ->
module: ``identity (16) + kind (1) + body``.

================  ==========================================  ============================
kind              body                                        meaning
================  ==========================================  ============================
``HELLO``         msgpack [name, info]                        register (repeated until
                                                              ``WELCOME``: slow joiners)
``BYE``           -                                           leaving cleanly
``SUB``/``UNSUB`` topic                                       (un)subscribe
``PUB``           data body, peer = empty, or the one         publish
                  receiver
``QUERY``         data body, peer = target (empty: any)       ask one handler
``RESP``          data body, peer = asker                     answer a query
``IDLE``          msgpack [sent, consumed]                    counts, when going idle
``COUNTS``        -                                           ask for everyone's counts
``WHO``           topic                                       who would handle a query
``QUIET``         msgpack token                               answer when the system is
                                                              quiescent (lockstep barrier)
``BEAT``          -                                           heartbeat (own socket);
                                                              from central: its instance id
``ASKED``         msgpack [[asker, query id], ...]            after a rejoin: queries it
                                                              still answers (taken only
                                                              within ASKED_WINDOW_S)
``DIRECT``        endpoint (empty: none)                      it answers queries directly
                                                              there too (ipc/direct.py)
``ROUTE``         msgpack [topic, target]                     where to ask a query directly
``COPY``          msgpack [query, reply]                      a direct query and its reply,
                                                              for central's recording
``PRESENCE``      -                                           tell me who connects and
                                                              leaves (or hello's info
                                                              ``presence``)
================  ==========================================  ============================

central -> module: ``WELCOME`` (msgpack list of connected names), ``REFUSE``
(reason), ``PUB``/``QUERY``/``RESP`` (data body, peer = sender, asker,
responder), ``ERROR`` (query id as 8 bytes, then text), ``CONNECT`` /
``DISCONNECT`` (name, with :data:`BROADCAST` for the identity: to each module that
watches presence, and a disconnect to those it routed direct queries to it),
``PRESENCE`` (msgpack list of connected names: the answer to ``PRESENCE``; the
``WELCOME``'s list is empty for a module that does not watch),
``GONE`` (to a module central removed without its goodbye: the reason; it
says hello again), ``BATCH`` (a msgpack list of frames for this module, in order:
what central had for it after one pass over what had arrived, see below),
``REPORTS`` (``b"\x01"``: send idle reports; ``b"\x00"``: not needed now),
``COUNTS`` (msgpack table), ``WHO`` (msgpack [topic, name or ""]), ``QUIET``
(the token, once every module's reported counts balance central's), ``ROUTE``
(msgpack [topic, target, name, endpoint, recording, error]: the module that would
answer, where it answers directly ("": it does not), whether central records, or
why the query may not be asked).

Direct queries (``ipc/direct.py``) go from the asker to the responder's own
socket and back, as ``QUERY``/``RESP``/``ERROR`` frames in the layout central
sends (identity field zero, peer = the sender's name), outside central's counts.

Batching. Central takes every frame that has arrived (up to a bound) before it
sends anything; what goes to one receiver then leaves as one ``BATCH`` frame
(a single frame as itself). A frame waits only for frames that had already
arrived with it, so batching adds no latency when traffic is light and saves a
send and a receive per message when it is heavy. A module does the same the
other way (``BATCH`` + identity + msgpack list): what it sends while it handles
what has arrived leaves together, once it is done or before it waits, as does
what it sends inside :meth:`ipc.Module.batch`. Central takes a module's batch as
the frames it holds, each checked as if it had come alone (a batch holds no
batch, hello or beat). At most ``BATCH_FRAMES`` frames or ``BATCH_BYTES`` go as
one batch.

Idle reports. A module reports its counts (``IDLE``) on going idle only while
central wants them: from the first quiescence wait or counts request until
``REPORTS_HOLD_S`` after the last one (the lockstep barrier asks every step, so
there they are always on). When it turns them on, every module reports afresh;
a report from before is never wrong, only stale (central's own counts have
moved past it), so quiescence is never declared on one.

A data body is ``header (24) + len (1) + topic + len (1) + peer + payload``;
central forwards it by swapping the peer field, never decoding the payload.
Only ``PUB``, ``QUERY``, ``RESP`` and ``ERROR`` are data messages: the ones
counted for quiescence and recorded.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import msgpack

from ipc.schema import message, pack

HELLO = b"H"
BYE = b"X"
SUB = b"S"
UNSUB = b"U"
PUB = b"P"
QUERY = b"Q"
RESP = b"R"
IDLE = b"I"
COUNTS = b"K"
WHO = b"O"
QUIET = b"Z"
BEAT = b"B"
ASKED = b"A"  # after a rejoin: the queries this module is still answering
WELCOME = b"W"
REFUSE = b"F"
ERROR = b"E"
CONNECT = b"C"
DISCONNECT = b"D"
GONE = b"G"  # central -> a module it has removed (no heartbeat in time): the reason
BATCH = b"M"  # several frames, in order (msgpack list of frames), either direction
REPORTS = b"V"  # central -> module: whether idle reports are wanted now (b"\x01" or b"\x00")
DIRECT = b"J"  # module -> central: the endpoint it answers queries at directly
ROUTE = b"T"  # where to ask a query directly (module -> central, and the answer)
COPY = b"Y"  # module -> central: a direct query and its reply, to be recorded
PRESENCE = b"N"  # module -> central: tell me of connects and disconnects (answer: names)
# module -> central: hand me the first clock tick at or after this simulated time (a float64,
# little-endian; negative: none), as if subscribed to it then (ipc/wakes.py).
WAKE = b"L"
WAKE_AT = struct.Struct("<d")

IDENT_LEN = 16
BROADCAST = b"\xff" * IDENT_LEN
PREFIX = 1 + IDENT_LEN  # kind + identity, in either order
NO_IDENTITY = bytes(IDENT_LEN)  # the identity field of frames on direct connections

# Header of every data message: sequence number (per sender), send time
# (wall clock, seconds since the epoch), query id (0: not a query), and the
# sender's simulated time (-1: its clock is the wall's), so that a receiver on
# a simulated clock is never behind the messages it gets.
HEADER = struct.Struct("<Qdqd")
HEADER_ERROR = struct.error
_TOPIC_AT = PREFIX + HEADER.size

HEARTBEAT_PERIOD_S = 0.2
# Liveness is libzmq's (ZMTP 3.1 heartbeats, in its I/O thread, which no busy Python thread
# can starve): central pings every connection at ZMTP_PING_IVL_MS and libzmq closes one
# that answers nothing for LIVENESS_S; central then finds the module unroutable and
# reports it disconnected. A process that dies closes its connection at once (reported
# within a sweep); one that is frozen answers nothing (reported after LIVENESS_S); a busy
# one's libzmq answers all the same (never reported). LIVENESS_S is longer than a stall of
# central's own that the system rides out (a central frozen for 3 s: its libzmq, frozen
# too, would otherwise time every connection out the moment it resumes).
LIVENESS_S = 5.0
ZMTP_PING_IVL_MS = 200
GONE_SWEPT_S = 1.0  # a module whose process died is swept by then (its connection closed)
# Any other silence: a module that says nothing at all (no beat, no data) for this long
# while its connection lives (a Python that is wedged, not busy) is given up on too.
SILENT_S = 30.0
SWEEP_PERIOD_S = 0.1
# Central beats to every module at the heartbeat period, with its instance id (8 bytes),
# which tells a module that central is back, or restarted. A module takes central as lost
# when libzmq closes the connection (its pings unanswered for LIVENESS_S, or the socket
# closed), or, failing that, when it has heard no beat for CENTRAL_SILENT_S; it rejoins the
# first central it hears again (docs/reliability.md).
CENTRAL_LOST_S = 0.8
CENTRAL_SILENT_S = 10.0
# What a module holds while central is lost (frames; the oldest dropped and counted).
HELD_MAX = 10_000
# After rejoining, what was held is sent this much later: the others rejoin meanwhile.
REJOIN_SETTLE_S = 0.5
HELLO_RETRY_S = 0.05
# Idle reports stay wanted this long (wall seconds) after the last quiescence wait or
# counts request, then central turns them off: no one is waiting on them.
REPORTS_HOLD_S = 2.0
# How long a module's close waits for what it sent to reach central (a burst queued behind
# central's per-connection receive queue drains at central's pace).
CLOSE_LINGER_S = 10.0
# A module that rejoins tells central the queries it is still answering, within this long
# of its hello (later claims are refused: they would let it answer others' queries).
ASKED_WINDOW_S = 5.0
MAX_ANSWERING = 4096  # queries a module keeps open (the oldest forgotten)
# The largest frame central takes (its PULL socket's ZMQ_MAXMSGSIZE; a module refuses to
# send a larger one, with a clear error, instead of having its connection dropped).
MAX_MESSAGE_BYTES = 64 * 1024 * 1024
# The most frames, and bytes, that go as one batch (either direction; a larger frame goes
# alone).
BATCH_FRAMES = 16
BATCH_BYTES = 64 * 1024


def new_identity() -> bytes:
    """A module's identity: 16 random bytes, the first never zero (ZeroMQ keeps routing ids
    that start with a zero byte for the ones it makes up)."""
    ident = bytearray(os.urandom(IDENT_LEN))
    ident[0] = ident[0] or 1
    return bytes(ident)


def beat_id(identity: bytes, generation: int = 0) -> bytes:
    """The routing id of a module's heartbeat socket: a new one (its generation, one byte)
    for each connection after its first closed."""
    return identity + b"b" + (bytes((generation % 255 + 1,)) if generation else b"")


def is_beat_id(rid: bytes, identity: bytes) -> bool:
    """Whether ``rid`` is one of the heartbeat socket routing ids of ``identity``."""
    n = len(identity)
    return len(rid) in (n + 1, n + 2) and rid[:n] == identity and rid[n : n + 1] == b"b"


def short(field: bytes, what: str) -> bytes:
    """A length-prefixed field (topics and names are at most 255 bytes)."""
    if len(field) > 255:
        raise ValueError(f"{what} {field[:40]!r}... is longer than 255 bytes")
    return bytes((len(field),)) + field


def data_frame(
    kind: bytes, ident: bytes, header: bytes, topic_field: bytes, peer: bytes, payload: bytes
) -> bytes:
    """A data frame from a module (``topic_field`` already length-prefixed)."""
    return b"".join((kind, ident, header, topic_field, short(peer, "module name"), payload))


def direct_frame(
    kind: bytes, header: bytes, topic_field: bytes, peer: bytes, payload: bytes
) -> bytes:
    """A data frame sent on a direct connection: central's layout (identity field zero),
    with the sender's own name in the peer field."""
    return b"".join((NO_IDENTITY, kind, header, topic_field, short(peer, "module name"), payload))


def direct_error(query_id: int, text: str) -> bytes:
    """An ``ERROR`` frame for a direct query (central's layout, identity field zero)."""
    return NO_IDENTITY + ERROR + query_id.to_bytes(8, "little", signed=True) + text.encode()


def unbatch(frame: bytes) -> list[bytes]:
    """The frames in a frame from central: the frames a ``BATCH`` holds, or the frame itself.

    Raises:
        ValueError: a batch that is not a list of frames.
    """
    if frame[IDENT_LEN:PREFIX] != BATCH:
        return [frame]
    return batched_frames(frame[PREFIX:])


def batched_frames(body: bytes) -> list[bytes]:
    """The frames a batch's body holds (either direction).

    Raises:
        ValueError: a body that is not a msgpack list of frames.
    """
    try:
        frames = msgpack.unpackb(body)
    except (msgpack.UnpackException, ValueError) as exc:
        raise ValueError(f"a batch that does not decode ({exc})") from None
    if not isinstance(frames, list) or not all(isinstance(f, bytes) for f in frames):
        raise ValueError("a batch that is not a list of frames")
    return frames


def batch(ident: bytes, frames: list[bytes]) -> bytes:
    """One frame for the module ``ident`` that holds ``frames``, in order."""
    return ident + BATCH + pack(frames)


def module_batch(ident: bytes, frames: list[bytes]) -> bytes:
    """One frame from the module ``ident`` to central that holds ``frames``, in order."""
    return BATCH + ident + pack(frames)


def parse_data(frame: bytes) -> tuple[int, float, int, bytes, bytes, bytes]:
    """Split a data frame (either direction) into seq, sent_at, query id, topic, peer, payload.

    Raises:
        ValueError: the frame is truncated or its lengths do not add up.
    """
    t_end, p_end, topic = peer_span(frame)
    seq, sent_at, qid, _ = HEADER.unpack_from(frame, PREFIX)
    return seq, sent_at, qid, topic, frame[t_end + 1 : p_end], frame[p_end:]


def peer_span(frame: bytes) -> tuple[int, int, bytes]:
    """Where a data frame's peer field starts and ends, and its topic.

    Raises:
        ValueError: the frame is truncated or its lengths do not add up.
    """
    if len(frame) < _TOPIC_AT + 2:
        raise ValueError(f"data frame of {len(frame)} bytes is too short")
    t_end = _TOPIC_AT + 1 + frame[_TOPIC_AT]
    if t_end >= len(frame):
        raise ValueError("data frame truncated in its topic")
    p_end = t_end + 1 + frame[t_end]
    if p_end > len(frame):
        raise ValueError("data frame truncated in its peer name")
    return t_end, p_end, frame[_TOPIC_AT + 1 : t_end]


def query_id(frame: bytes) -> int:
    """The query id in a data frame's header."""
    return HEADER.unpack_from(frame, PREFIX)[2]


def pack_header(seq: int, sent_at: float, query_id: int, sim_time: float = -1.0) -> bytes:
    """Pack a data-message header."""
    return HEADER.pack(seq, sent_at, query_id, sim_time)


_SIM_TIME = struct.Struct("<d")
_SIM_AT = PREFIX + HEADER.size - _SIM_TIME.size


def sim_time(frame: bytes) -> float:
    """The sender's simulated time in a data frame's header (-1: none)."""
    return _SIM_TIME.unpack_from(frame, _SIM_AT)[0]


@dataclass(slots=True, frozen=True)
class Counts:
    """What one module has done with data messages, for quiescence detection.

    ``consumed`` counts every received message that is finished with: handled,
    dropped by a full queue, or rejected as malformed. A system is quiescent
    when central has delivered to each module exactly what it consumed, and
    has received from each module exactly what it sent.
    """

    sent: int = 0
    received: int = 0
    handled: int = 0
    dropped: int = 0
    bad: int = 0
    handler_errors: int = 0

    @property
    def consumed(self) -> int:
        return self.handled + self.dropped + self.bad


@message("ipc.ClockTick", priority=100, hold=False)
class ClockTick:
    """Simulated time, published by whoever owns the clock (the simulator).

    Fields:
        time: simulated seconds since the run started.
        step: the step number (0 for the first tick).
    """

    time: float
    step: int = 0
