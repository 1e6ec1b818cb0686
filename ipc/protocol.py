"""The bus protocol in one place: frame kinds, the message header, and the bus's own messages.

Every module talks to central over one ZeroMQ DEALER socket (central is a
ROUTER). Frames, module -> central:

============  ==================================================  =========================
kind          frames after the kind                               meaning
============  ==================================================  =========================
``HELLO``     name, info (msgpack dict)                           register under a name
``BYE``       -                                                   leaving cleanly
``SUB``       topic                                               subscribe
``UNSUB``     topic                                               unsubscribe
``PUB``       topic, header, payload                              publish
``QUERY``     topic, target name (empty: any handler), header,    ask; the reply goes only
              payload                                             to the asker
``RESP``      asker name, header, reply topic, payload            answer a query
``IDLE``      msgpack [sent, consumed]                            counts when going idle
``COUNTS``    -                                                   ask for everyone's counts
``WHO``       topic                                               who would handle a query
``BEAT``      the module's socket identity                        heartbeat (own socket)
============  ==================================================  =========================

central -> module: ``WELCOME`` (msgpack list of connected names), ``REFUSE``
(reason), ``PUB`` (topic, sender, header, payload), ``QUERY`` (topic, asker,
header, payload), ``RESP`` (responder, header, reply topic, payload),
``ERROR`` (query id, text), ``CONNECT`` / ``DISCONNECT`` (name), ``COUNTS``
(msgpack table), ``WHO`` (topic, name or empty).

Only ``PUB``, ``QUERY``, ``RESP`` (and ``ERROR``, a reply from central) are data messages: they are the ones
counted for quiescence, recorded, and subject to queue lengths and priorities.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from ipc.schema import message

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
BEAT = b"B"
WELCOME = b"W"
REFUSE = b"F"
ERROR = b"E"
CONNECT = b"C"
DISCONNECT = b"D"

DATA_KINDS = (PUB, QUERY, RESP)

# Header of every data message: sequence number (per sender), send time
# (wall clock, seconds since the epoch), query id (0: not a query).
HEADER = struct.Struct("<Qdq")
HEADER_ERROR = struct.error

HEARTBEAT_PERIOD_S = 0.2
# A module silent this long is reported disconnected; with the sweep period
# below that makes "within one second" with margin.
LIVENESS_S = 0.7
SWEEP_PERIOD_S = 0.1


def pack_header(seq: int, sent_at: float, query_id: int) -> bytes:
    """Pack a data-message header."""
    return HEADER.pack(seq, sent_at, query_id)


def unpack_header(raw: bytes) -> tuple[int, float, int]:
    """Unpack a data-message header; raises struct.error if it is malformed."""
    return HEADER.unpack(raw)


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


@message("ipc.ClockTick", priority=100)
class ClockTick:
    """Simulated time, published by whoever owns the clock (the simulator).

    Fields:
        time: simulated seconds since the run started.
        step: the step number (0 for the first tick).
    """

    time: float
    step: int = 0
