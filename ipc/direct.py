"""Direct queries: a query and its reply that skip central, as IPC's direct connections did.

A module that answers queries may also answer them on a socket of its own
(:meth:`ipc.Module.offer_direct`): a ROUTER bound at an endpoint it tells central.
An asker that asks with ``direct=True`` asks central once where the query goes (the
``ROUTE`` exchange: central checks the permissions, picks the module it would route
the query to, and gives that module's endpoint), then sends the query on a DEALER of
its own connected there, and the reply comes back on it: two hops instead of four.

What central keeps for a direct query, and what it does not:

- who may ask what: checked when the route is given (per topic and target, cached by
  the asker until the responder leaves the bus);
- the recording: when central records, the asker sends it a copy of each direct query
  and its reply (``COPY``) after the reply has come, off the round trip;
- presence: a responder that leaves fails the direct queries waiting on it, as central
  would (``QueryError``), and its route is forgotten;
- quiescence, by the asker's word: central never sees the exchange, so an asker with a
  direct query open reports one message more sent than central has counted (its idle
  report), and no quiescence wait closes until the reply is in. Simulated time is not
  kept: a module on a simulated clock (a lockstep run, whose clock central checks on
  every message) may not ask directly.
- not CURVE: direct connections are plaintext, so a module that connects with keys
  neither offers nor asks directly;
- not central's backlog or its hold while central restarts: a direct query needs no
  central once its route is known, and waits on ZeroMQ's own queues.

Frames on a direct connection are central's layout (:func:`ipc.protocol.direct_frame`).
"""

from __future__ import annotations

import logging
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import msgpack
import zmq

from ipc import protocol as P
from ipc import wire
from ipc.errors import IpcError, QueryError
from ipc.inbox import PEER, QUERY_ID, Incoming
from ipc.schema import MessageSpec, pack

if TYPE_CHECKING:
    from ipc.module import Envelope, Module, PendingQuery

log = logging.getLogger("ipc.module")

DEFAULT_DIRECT_ADDRESS = "tcp://127.0.0.1:*"


class Route(NamedTuple):
    """Where a query goes directly: the module that answers it, and its endpoint."""

    name: str
    endpoint: str
    recording: bool  # whether central records: then the asker sends it copies


def check_endpoint(endpoint: str) -> str:
    """An endpoint a direct socket may be bound at or connected to (tcp:// or ipc://).

    Raises:
        ValueError: another transport, or longer than 255 bytes.
    """
    if not endpoint.startswith(("tcp://", "ipc://")) or len(endpoint.encode()) > 255:
        raise ValueError(
            f"a direct endpoint is tcp://HOST:PORT or ipc://PATH of at most 255 bytes, "
            f"got {endpoint[:60]!r}"
        )
    return endpoint


class DirectServer:
    """The answering side: one ROUTER socket, bound, that askers connect to."""

    def __init__(self, ctx: zmq.Context, address: str, max_message_bytes: int) -> None:
        check_endpoint(address)
        sock = ctx.socket(zmq.ROUTER)
        sock.setsockopt(zmq.LINGER, 500)
        sock.setsockopt(zmq.MAXMSGSIZE, max_message_bytes)
        # An asker gone before its reply: the send fails (EHOSTUNREACH) instead of
        # vanishing, and is logged.
        sock.setsockopt(zmq.ROUTER_MANDATORY, 1)
        sock.bind(address)
        self.sock = sock
        self.endpoint: str = sock.getsockopt_string(zmq.LAST_ENDPOINT)

    def take(self) -> tuple[bytes, bytes] | None:
        """One query waiting, as (the asker's routing id, its frame), or None. One per
        call: what is behind it wakes the next poll at once, and the empty receive that
        would end a loop costs 3 us (wire.py)."""
        sock = self.sock
        try:
            rid = sock.recv(wire.NOBLOCK)
        except zmq.Again:
            return None
        frame = sock.recv(wire.NOBLOCK)  # a ROUTER gives the routing id, then the rest
        if sock.rcvmore:  # not ours (a frame is one part): dropped
            while sock.rcvmore:
                sock.recv(wire.NOBLOCK)
            return None
        return rid, frame

    def send(self, rid: bytes, frame: bytes) -> bool:
        """Send a reply to the asker ``rid``; False if it is gone (or its queue is full)."""
        try:
            wire.send_to(self.sock, rid, frame)
        except zmq.ZMQError:
            return False
        return True

    def close(self) -> None:
        self.sock.close(0)
        if self.endpoint.startswith("ipc://"):
            # libzmq leaves Unix socket files behind (as central's: broker.py).
            Path(self.endpoint[len("ipc://") :]).unlink(missing_ok=True)


class DirectLinks:
    """The asking side: the routes central gave, and one DEALER per responder endpoint."""

    def __init__(self, ctx: zmq.Context) -> None:
        self._ctx = ctx
        self.routes: dict[tuple[bytes, str], Route | None] = {}  # (topic, target) -> route
        self.socks: dict[str, zmq.Socket] = {}  # endpoint -> socket

    def socket(self, endpoint: str) -> tuple[zmq.Socket, bool]:
        """The socket connected to ``endpoint``, and whether it was made now."""
        sock = self.socks.get(endpoint)
        if sock is not None:
            return sock, False
        sock = self._ctx.socket(zmq.DEALER)
        # Not the module's identity: that one is never told to another module (protocol.py).
        sock.setsockopt(zmq.ROUTING_ID, b"d" + os.urandom(P.IDENT_LEN))
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.SNDHWM, 10_000)
        sock.connect(check_endpoint(endpoint))
        self.socks[endpoint] = sock
        return sock, True

    def forget(self, name: str) -> list[zmq.Socket]:
        """Drop the routes to module ``name`` (it left, or stopped handling a message) and
        return their sockets, for the caller to stop polling and close. Routes that found
        no direct endpoint are dropped too: the module may offer one now."""
        gone = {r.endpoint for r in self.routes.values() if r is not None and r.name == name}
        self.routes = {k: r for k, r in self.routes.items() if r is not None and r.name != name}
        return [self.socks.pop(e) for e in gone if e in self.socks]

    def close(self) -> None:
        for sock in self.socks.values():
            sock.close(0)
        self.socks.clear()
        self.routes.clear()


# The inbox's kind for a query that came on a direct connection (never on the wire).
DIRECT_QUERY = b"q"


class DirectQueries:
    """:class:`ipc.Module`'s direct queries (this module's docstring says what they keep)."""

    def _init_direct(self: Module) -> None:
        self._direct: DirectServer | None = None
        self._links = DirectLinks(self._ctx)
        # Direct queries this module is answering: (asker, query id) -> its routing id.
        self._direct_asked: dict[tuple[str, int], bytes] = {}
        # Direct queries this module waits on: query id -> (the module asked, the query's
        # frame if central records, for the copy).
        self._direct_pending: dict[int, tuple[str, bytes | None]] = {}

    def offer_direct(self: Module, address: str = DEFAULT_DIRECT_ADDRESS) -> str:
        """Answer queries directly too, on a socket of this module's own (:mod:`ipc.direct`).

        Askers that ask with ``query(..., direct=True)`` then reach this module in two hops
        instead of four; everything else still goes through central. Offer before others
        ask: an asker caches where a query goes until this module leaves the bus.

        Args:
            address: where to bind: ``tcp://HOST:PORT`` (``*`` for a port the system
                picks: the default, on loopback) or ``ipc://PATH``. Askers must be able
                to reach it (another network namespace cannot reach a loopback port).

        Returns:
            The endpoint bound, as askers connect to it.

        Raises:
            IpcError: this module connects with CURVE keys (direct connections are
                plaintext).
            ValueError: not a tcp:// or ipc:// address.
            zmq.ZMQError: the address is in use.
        """
        if self._keys is not None:
            raise IpcError(
                f"module {self.name!r} connects with CURVE keys; direct connections are "
                "plaintext, so it answers through central only"
            )
        if self._direct is None:
            self._direct = DirectServer(self._ctx, address, self.max_message_bytes)
            for topic, sub in self._subs.items():  # (subscribe() adds the later ones)
                self._inbox.configure(topic + b"!", None, sub.priority, counted=False)
            self.add_reader(self._direct.sock, self._on_direct_queries)
            self._control(P.DIRECT, self._direct.endpoint.encode())
        return self._direct.endpoint

    # -------------------------------------------------------------- asking

    def _direct_route(
        self: Module, spec: MessageSpec, to: str | None, timeout: float
    ) -> Route | None:
        """Where to ask ``spec``'s query directly, or None: through central.

        Raises:
            IpcError: this module is on a simulated clock, or connects with CURVE keys.
            QueryError: central says the query cannot be asked (not permitted, nobody
                handles it, ``to`` is not connected or does not handle it).
        """
        if self._sim_clock:
            raise IpcError(
                f"module {self.name!r} is on a simulated clock: its queries go through "
                "central, whose lockstep barrier must count every message (direct=False)"
            )
        if self._keys is not None:
            raise IpcError(
                f"module {self.name!r} connects with CURVE keys; direct connections are "
                "plaintext (direct=False)"
            )
        key = (spec.topic, to or "")
        routes = self._links.routes
        if key in routes:
            return routes[key]
        if self._central_state != "up":
            return None  # through central: held until it is back
        body = pack([spec.name, to or ""])
        reply = self._ask_central(P.ROUTE, body, min(timeout, 2.0))
        if reply is None:
            return None
        topic, target, name, endpoint, recording, error = msgpack.unpackb(reply)
        if (topic, target) != (spec.name, to or ""):
            return None  # the answer to an earlier request that timed out
        if error:
            raise QueryError(error)
        route = Route(name, endpoint, bool(recording)) if endpoint else None
        routes[key] = route
        return route

    def _ask_directly(
        self: Module, pending: PendingQuery, spec: MessageSpec, msg: Any, route: Route
    ) -> None:
        """Send ``pending``'s query to ``route``'s module on the direct connection."""
        sock, made = self._links.socket(route.endpoint)
        if made:
            self.add_reader(sock, self._on_direct_replies)
        frame = P.direct_frame(
            P.QUERY,
            self._header(pending.query_id),
            spec.topic_field,
            self.name.encode(),
            spec.encode(msg),
        )
        self._check_size(frame)
        self._flush_out()  # what this module sent before the query leaves before it
        try:
            wire.send(sock, frame)
        except zmq.Again:
            raise IpcError(
                f"module {self.name!r}: {route.name!r} at {route.endpoint} is not taking "
                "direct queries"
            ) from None
        self._pending[pending.query_id] = pending
        self._direct_pending[pending.query_id] = (route.name, frame if route.recording else None)

    def _on_direct_replies(self: Module, sock: zmq.Socket) -> None:
        """Take the replies (and errors) that came on a direct connection: until one
        answers a query waiting here (what is behind it wakes the next poll at once, and
        the empty receive that would end the loop costs 3 us: wire.py)."""
        while True:
            try:
                frame = sock.recv(wire.NOBLOCK)
            except zmq.Again:
                return
            kind = frame[P.IDENT_LEN : P.PREFIX]
            try:
                if kind == P.RESP:
                    seq, sent_at, qid, topic, peer, payload = P.parse_data(frame)
                    asked = self._direct_pending.get(qid)
                    if asked is None or peer.decode() != asked[0]:
                        continue  # late (timed out) or not from the module asked
                    del self._direct_pending[qid]
                    self._on_reply(asked[0], seq, sent_at, qid, topic, payload, counted=False)
                    if asked[1] is not None:
                        self._control(P.COPY, pack([asked[1], frame]))
                    return
                elif kind == P.ERROR:
                    qid = int.from_bytes(frame[P.PREFIX : P.PREFIX + 8], "little", signed=True)
                    asked = self._direct_pending.pop(qid, None)
                    if asked is None:
                        continue
                    # It no longer handles it (it unsubscribed): ask central where next time.
                    self._forget_direct(asked[0], fail=False)
                    error = QueryError(frame[P.PREFIX + 8 :].decode(errors="replace"))
                    self._on_query_error(qid, error, counted=False)
                else:
                    raise ValueError(f"a frame of kind {kind!r} on a direct connection")
            except (ValueError, UnicodeDecodeError, P.HEADER_ERROR) as exc:
                log.warning("%s: malformed direct reply dropped (%s)", self.name, exc)

    def _forget_direct(self: Module, name: str, fail: bool = True) -> None:
        """Module ``name`` left (or no longer handles what it was asked): its routes go,
        and (``fail``) the direct queries waiting on it fail, as central fails routed ones."""
        for sock in self._links.forget(name):
            self.remove_reader(sock)
            sock.close(0)
        if not fail:
            return
        for qid, (asked, _) in list(self._direct_pending.items()):
            if asked == name:
                del self._direct_pending[qid]
                pending = self._pending.get(qid)
                what = pending.name if pending is not None else "?"
                error = QueryError(f"query {what!r}: module {name!r} disconnected")
                self._on_query_error(qid, error, counted=False)

    # ------------------------------------------------------------ answering

    def _on_direct_queries(self: Module, sock: zmq.Socket) -> None:
        """Queue a query that came on this module's direct socket, as central's are."""
        assert self._direct is not None
        taken = self._direct.take()
        if taken is None:
            return
        rid, frame = taken
        try:
            if frame[P.IDENT_LEN : P.PREFIX] != P.QUERY:
                raise ValueError(f"a frame of kind {frame[P.IDENT_LEN : P.PREFIX]!r}")
            seq, sent_at, qid, topic, peer, payload = P.parse_data(frame)
            asker = peer.decode()
        except (ValueError, UnicodeDecodeError, P.HEADER_ERROR) as exc:
            log.warning("%s: malformed direct query dropped (%s)", self.name, exc)
            return
        if topic not in self._subs:
            what = topic.decode(errors="replace")
            self._refuse_directly(rid, qid, f"does not handle {what!r}")
            return
        asked = self._direct_asked
        if len(asked) >= P.MAX_ANSWERING:
            del asked[next(iter(asked))]
        asked[asker, qid] = rid
        # A queue of its own (topic + "!"), beside the routed queries' (topic + "?") at the
        # same priority, that does not count for quiescence.
        self._inbox.push(DIRECT_QUERY, topic + b"!", asker, seq, sent_at, qid, payload, time.time())

    def _refuse_directly(self: Module, rid: bytes, qid: int, why: str) -> None:
        """Tell the asker ``rid`` why its direct query ``qid`` gets no reply."""
        if self._direct is not None and rid:
            self._direct.send(rid, P.direct_error(qid, f"module {self.name!r} {why}"))

    def _refuse_queued(self: Module, item: Incoming, why: str) -> None:
        """Tell the asker of a queued direct query why it gets no reply."""
        asker, qid = item[PEER], item[QUERY_ID]
        self._refuse_directly(self._direct_asked.pop((asker, qid), b""), qid, why)

    def _answer_directly(self: Module, env: Envelope, spec: MessageSpec, payload: bytes) -> None:
        """Send the reply to a direct query back on the connection it came on."""
        rid = self._direct_asked.pop((env.sender, env.query_id), None)
        frame = P.direct_frame(
            P.RESP, self._header(env.query_id), spec.topic_field, self.name.encode(), payload
        )
        self._check_size(frame)
        if rid is None or self._direct is None or not self._direct.send(rid, frame):
            log.warning(
                "%s: the reply to %r's direct query %r was not sent: the asker is gone",
                self.name,
                env.sender,
                env.name,
            )
