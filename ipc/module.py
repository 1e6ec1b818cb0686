"""A module on the bus: publish, subscribe, query, and the event loop that services them.

Typical use::

    import ipc

    @ipc.message("demo.Ping")
    class Ping:
        n: int

    with ipc.Module("pinger") as bus:          # finds central via $SYNDICATE_CENTRAL
        bus.subscribe(Ping, lambda msg, env: print(msg.n, "from", env.sender))
        bus.publish(Ping(1))
        bus.listen(0.1)

Handlers are called as ``handler(msg, env)`` from :meth:`Module.listen`,
:meth:`Module.dispatch` or while a blocking :meth:`Module.query` waits; never
from another thread. A handler that raises is logged and counted
(``counts.handler_errors``); the loop goes on (``strict=True`` re-raises).

Times: ``env.sent_at`` and ``env.received_at`` are wall-clock seconds since
the epoch, so message age can be measured across processes on one host.
Timers read the module's clock (wall or simulated). Query timeouts are wall
seconds: they detect failures, which is a wall-clock matter.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgpack
import zmq

from ipc import protocol as P
from ipc import wire
from ipc.address import central_address
from ipc.auth import apply_client_keys, client_keys, keys_from_env
from ipc.clock import Clock, WallClock
from ipc.direct import DIRECT_QUERY, DirectQueries
from ipc.errors import ConnectError, IpcError, MessageError, QueryError, QueryTimeout
from ipc.inbox import Inbox, Incoming
from ipc.protocol import ClockTick, Counts
from ipc.router import FrameRouter
from ipc.schema import MessageSpec, lookup, pack, spec_of
from ipc.timers import Timer, TimerQueue

_TICK_SPEC = spec_of(ClockTick)
_TICK_TOPIC = _TICK_SPEC.topic

log = logging.getLogger("ipc.module")

Handler = Callable[[Any, "Envelope"], Any]
_KEEP: Any = object()  # "leave this setting as it is"
_HWM = 100_000
_MAX_TIMEOUT_MS = 2**31 - 1  # ZeroMQ takes timeouts as C ints
# What a thread's modules have queued to send (see Module.batch): flushed, all of them,
# before any of them waits, so that no module waits on a reply to what another module
# of the same thread has not sent yet. Per thread: a ZeroMQ socket is not thread-safe.
_queued = threading.local()


def _flush_thread() -> None:
    """Send what every module of this thread has queued."""
    mods = getattr(_queued, "modules", None)
    while mods:
        mods.pop()._flush_out()


@dataclass(slots=True)
class Envelope:
    """Who sent a message, when, and (for a query) how to answer it.

    Attributes:
        name: the message name.
        sender: the module that published it (or asked, for a query; or answered, for a reply).
        seq: the sender's sequence number for it (every data message it sends counts).
        sent_at: wall time of sending (seconds since the epoch).
        received_at: wall time it came off the socket here.
        query_id: non-zero for a query; pass the envelope to :meth:`Module.respond`.
        direct: the query came on a direct connection (:mod:`ipc.direct`); its reply goes
            back on it.
    """

    name: str
    sender: str
    seq: int
    sent_at: float
    received_at: float
    query_id: int = 0
    responded: bool = False
    direct: bool = False

    @property
    def age(self) -> float:
        """Seconds from sending to receipt."""
        return self.received_at - self.sent_at

    @property
    def is_query(self) -> bool:
        return self.query_id != 0


@dataclass(eq=False)
class PendingQuery:
    """A query sent and not yet answered (returned by :meth:`Module.query_notify`)."""

    query_id: int
    name: str
    target: str | None
    handler: Callable[[Any, Envelope], None] | None = None
    on_error: Callable[[QueryError], None] | None = None
    deadline: float | None = None  # monotonic wall time
    done: bool = False
    reply: Any = None
    envelope: Envelope | None = None
    error: QueryError | None = None


@dataclass
class _Subscription:
    spec: MessageSpec
    # A tuple, replaced on change: dispatch iterates it without a copy, and a handler that
    # subscribes or unsubscribes meanwhile changes the next message's handlers, not this one's.
    handlers: tuple[Handler, ...] = ()
    queue_length: int | None = None
    priority: int = 0


class _Heartbeat(threading.Thread):
    """Sends a heartbeat to central from its own socket, so a busy handler never starves it,
    and hears central's beats on a socket of its own, so a busy module still tells a lost
    central from a slow one. Its findings (``state``: "up", "lost" or "back"; ``changes``,
    counted) are read by the module's own thread, which acts on them."""

    def __init__(
        self,
        ctx: zmq.Context,
        address: str,
        identity: bytes,
        name: str,
        hello: Callable[[bool], bytes],
        keys: tuple[bytes, bytes, bytes] | None = None,
    ) -> None:
        super().__init__(name=f"ipc-heartbeat-{identity.hex()[:8]}", daemon=True)
        self._ctx, self._address, self._identity = ctx, address, identity
        self._keys = keys
        self._frame = P.BEAT + identity
        # Its hello while central is lost: the plain one, or after its connection closed
        # (central stalled, and will count us afresh) the fresh one.
        # (Made when sent: it says whether we watch presence, which may change.)
        self._name, self._make_hello, self._fresh = name, hello, False
        self._stop_event = threading.Event()
        # stop() writes to this pipe to wake the thread from its wait for central's beats:
        # a module's close took up to a heartbeat period (0.2 s) without it.
        self._wake_r, self._wake_w = os.pipe()
        self.state = "up"
        self.changes = 0
        self.instance = b""  # the central heard last
        self.first_instance = b""  # the central heard first
        self.last_beat = time.monotonic()
        self.closed = 0  # losses by a closed connection (central then forgot us)

    def _open(self, generation: int) -> tuple[zmq.Socket, zmq.Socket]:
        """The heartbeat socket (and its monitor) of this ``generation``: each connection
        after a close has a routing id of its own, so that central, which may still hold
        the closed one's (it stalled), takes the new one at once."""
        sock = self._ctx.socket(zmq.DEALER)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.ROUTING_ID, P.beat_id(self._identity, generation))
        sock.setsockopt(zmq.SNDHWM, 10)  # beats that cannot go are stale: never queue many
        if self._keys is not None:
            apply_client_keys(sock, self._keys)
        # Central's liveness from libzmq: this connection is pinged in libzmq's I/O thread,
        # and closed by it when central answers nothing (frozen, gone); the close is an
        # event here. A starved thread reads it late, but never sees one that did not
        # happen: central is not taken as lost for want of our own time to listen.
        wire.zmtp_heartbeats(sock, P.CENTRAL_LOST_S)
        monitor = sock.get_monitor_socket(zmq.EVENT_DISCONNECTED)
        sock.connect(self._address)
        return sock, monitor

    def run(self) -> None:
        generation = 0
        sock, monitor = self._open(generation)
        poller = zmq.Poller()
        poller.register(sock, zmq.POLLIN)
        poller.register(monitor, zmq.POLLIN)
        poller.register(self._wake_r, zmq.POLLIN)
        next_beat = 0.0
        try:
            while not self._stop_event.is_set():
                now = time.monotonic()
                if now >= next_beat:
                    with contextlib.suppress(zmq.Again):
                        sock.send(self._frame, zmq.NOBLOCK)
                        if self.state == "lost":
                            # A central that comes back does not know us, and beats only
                            # to modules it knows: our hello is how it learns of us.
                            sock.send(self._make_hello(self._fresh), zmq.NOBLOCK)
                    next_beat = now + P.HEARTBEAT_PERIOD_S
                ready = dict(poller.poll(max(1, int((next_beat - now) * 1000))))
                if self._wake_r in ready:
                    continue  # stopping
                closed = False
                if monitor in ready:
                    while True:
                        try:
                            monitor.recv_multipart(zmq.NOBLOCK)
                        except zmq.Again:
                            break
                        closed = True
                if sock in ready:
                    while True:
                        try:
                            frame = sock.recv(zmq.NOBLOCK)
                        except zmq.Again:
                            break
                        self._heard(frame[P.PREFIX : P.PREFIX + 8])
                if closed:  # a new connection, under a new routing id
                    for old in (sock, monitor):
                        poller.unregister(old)
                    sock.disable_monitor()
                    monitor.close(0)
                    sock.close()
                    generation += 1
                    sock, monitor = self._open(generation)
                    poller.register(sock, zmq.POLLIN)
                    poller.register(monitor, zmq.POLLIN)
                    next_beat = 0.0
                silent = time.monotonic() - self.last_beat
                if self.state != "lost" and (closed or silent > P.CENTRAL_SILENT_S):
                    self._lost("its connection closed" if closed else f"no beat for {silent:.1f} s")
        finally:
            sock.disable_monitor()
            monitor.close(0)
            sock.close()
            os.close(self._wake_r)

    def _lost(self, why: str) -> None:
        self.state = "lost"
        self.changes += 1
        if why.startswith("its connection closed"):
            self.closed += 1
            self._fresh = True
        log.warning("%s: central lost (%s); holding what is sent until it is back", self._name, why)

    def _heard(self, instance: bytes) -> None:
        self.last_beat = time.monotonic()
        if not self.instance:
            self.instance = self.first_instance = instance
        elif self.state == "lost" or instance != self.instance:
            new = instance != self.instance
            self.instance, self.state = instance, "back"
            self.changes += 1
            log.warning("%s: central is back%s", self._name, " (restarted)" if new else "")

    def stop(self) -> None:
        """Stop the thread and wait for it (up to 2 s). Once only: the pipe is closed, and
        its number may be another file's afterwards."""
        if self._wake_w < 0:
            return
        self._stop_event.set()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")
        self.join(timeout=2.0)
        os.close(self._wake_w)
        self._wake_w = -1


class Module(DirectQueries):
    """One named participant on the bus.

    Args:
        name: unique among connected modules; central refuses a name in use.
        central: central's address (default ``$SYNDICATE_CENTRAL``, else
            ``tcp://127.0.0.1:1381``). ``inproc://`` needs the same context as central.
        clock: what timers read; :class:`ipc.WallClock` by default. A clock
            with an ``attach(module)`` method (:class:`ipc.SimClock`) is attached.
        context: the ZeroMQ context (default: the process-wide instance).
        canonical_order: dispatch messages of equal priority by (sender,
            sequence number) rather than arrival: for deterministic lockstep runs.
        connect_timeout: seconds to wait for central to accept us.
        keys: a key folder (:mod:`ipc.auth`; default ``$SYNDICATE_KEYS``): connect with
            CURVE, with the key named for this module.
        strict: re-raise exceptions from handlers instead of logging them.

    Raises:
        ConnectError: central did not answer in time, or refused the name.
    """

    def __init__(
        self,
        name: str,
        central: str | None = None,
        *,
        clock: Clock | None = None,
        context: zmq.Context | None = None,
        canonical_order: bool = False,
        connect_timeout: float = 5.0,
        strict: bool = False,
        keys: str | Path | None = None,
        presence: bool = False,
    ) -> None:
        if not name or not isinstance(name, str):
            raise ValueError(f"module name must be a non-empty string, got {name!r}")
        if len(name.encode()) > 255:
            raise ValueError(f"module name {name[:40]!r}... is longer than 255 bytes")
        self.max_message_bytes = P.MAX_MESSAGE_BYTES
        self.name = name
        self.address = central_address(central)
        self.clock: Clock = clock or WallClock()
        self.strict = strict
        self._ctx = context or zmq.Context.instance()
        self._identity = P.new_identity()
        keys = keys or keys_from_env()
        self._keys = client_keys(keys, name) if keys else None  # before any socket exists
        # One socket both ways (protocol.py): its routing id is our identity, so central
        # knows every frame on it as ours, and delivers to it only what is ours.
        self._sock = self._ctx.socket(zmq.DEALER)
        self._sock.setsockopt(zmq.ROUTING_ID, self._identity)
        self._sock.setsockopt(zmq.LINGER, 500)
        self._sock.setsockopt(zmq.SNDHWM, _HWM)
        self._sock.setsockopt(zmq.RCVHWM, _HWM)
        self._sock.setsockopt(zmq.SNDTIMEO, 5000)
        # No ping timeout here: a central that stalls keeps this connection (and what is on
        # it); the heartbeat socket's tells its loss (_Heartbeat).
        if self._keys is not None:
            apply_client_keys(self._sock, self._keys)
        self._rcvtimeo = -1  # the socket's receive timeout (ms), as last set
        self._poller = zmq.Poller()  # used when there are readers beside the socket
        self._poller.register(self._sock, zmq.POLLIN)
        self._readers: dict[Any, Callable[[Any], None]] = {}
        self._busy: list[Callable[[], bool]] = []  # hold_idle_while
        self._idlers: list[Callable[[], object]] = []  # on_idle

        self._subs: dict[bytes, _Subscription] = {}
        self._inbox = Inbox(canonical=canonical_order)
        self._timers = TimerQueue()
        self._pending: dict[int, PendingQuery] = {}
        self._answering: dict[tuple[str, int], None] = {}  # (asker, query id) not answered
        self._events: deque[Callable[[], None]] = deque()
        self._replies: dict[bytes, bytes] = {}
        self._connect_handlers: list[Callable[[str], None]] = []
        self._disconnect_handlers: list[Callable[[str], None]] = []
        self._peers: set[str] = set()
        # Presence notices come only to a module that asked (presence=True, or the first
        # on_connect/on_disconnect/is_connected/peers): with every module told of every
        # other, joining costs central the square of the fleet.
        self._presence = presence
        self._presence_known = False  # the names of those connected have come
        self._init_direct()

        self._seq = 0
        self._query_ids = itertools.count(1)
        self._sent = self._received = self._handled = self._bad = self._errors = 0
        # Messages that did not fit their declared types and ranges, by sender (dropped).
        self._bad_from: dict[str, int] = {}
        self._bad_said: set[tuple[str, str]] = set()
        # The frames central sends, by kind (a new kind: one entry in _frame_table).
        self._frames = FrameRouter(self._frame_table(), self._on_bad_frame)
        self._reported: tuple[int, int] | None = None
        self._reports_wanted = False  # central says whether idle reports are wanted now
        self._quiet_token = 0
        self._stopped = False
        self._closed = False
        self._sim_clock = bool(getattr(self.clock, "simulated", False))
        observe = getattr(self.clock, "observe", None)
        self._observe: Callable[[float], None] | None = observe if self._sim_clock else None
        self._demand_clock = bool(getattr(self.clock, "on_demand", False))
        self._clock_holds = 0
        self._clock_on = False  # taking every tick
        # On the tick's own clock, timers alone need no tick but their own: central hands the
        # module the one due at its next timer (ipc/wakes.py). (A clock taken from another
        # message, the poses, takes every one of them while it is needed.)
        self._wakeable = self._demand_clock and getattr(self.clock, "message", None) is ClockTick
        self._wake_sent: float | None = None  # the time central was last asked to wake us at
        # Central's presence (see _Heartbeat): what is sent while it is lost is held here.
        self._central_state = "up"
        self._central_seen = 0  # the heartbeat thread's changes acted on
        self._central_handlers: list[Callable[[str], None]] = []
        self._held: deque[bytes] = deque()
        # Sends are queued while the module handles what arrived (and inside batch()),
        # and leave as one BATCH frame when it is done or about to wait (protocol.py).
        self._batching = 0
        self._outq: list[bytes] = []
        self._outq_bytes = 0
        self.held_dropped = 0  # frames dropped from a full hold while central was lost
        self.stale_dropped = 0  # messages of types not held (hold=False) while it was lost
        self._rejoin_hello = b""
        self._rejoin_retry = 0.0
        self._flush_at = 0.0
        self._regrace: tuple[float, set[str]] | None = None  # peers to hear again, by when
        self._base = (0, 0)  # (sent, consumed) before the present central
        self._base_then = (0, 0)  # what the base becomes if the central is a new one
        self._joined = b""  # the instance of the central we last (re)joined
        self._forgotten = False  # central said we were gone (swept): it counts afresh
        self._closed_seen = 0  # the heartbeat's closed connections acted on

        self._sock.connect(self.address)
        self._register(connect_timeout)
        self._heartbeat = _Heartbeat(
            self._ctx,
            self.address,
            self._identity,
            name,
            self._hello_frame,
            self._keys,
        )
        self._heartbeat.start()
        attach = getattr(self.clock, "attach", None)
        if attach is not None and not self._demand_clock:
            attach(self)

    # ------------------------------------------------------------------ setup

    def _hello_frame(self, fresh: bool = False) -> bytes:
        info: dict[str, Any] = {"pid": os.getpid(), "host": socket.gethostname()}
        if fresh:  # our connection closed: count us afresh (central may not know yet)
            info["fresh"] = True
        if self._presence:
            info["presence"] = True
        return P.HELLO + self._identity + msgpack.packb([self.name, info])

    def _register(self, timeout: float) -> None:
        hello = self._hello_frame()
        deadline = time.monotonic() + timeout
        refused_until: float | None = None
        while True:
            # Repeat HELLO until central's answer gets through (a slow joiner, a central
            # still starting). A connection not made yet (or refused by CURVE) takes
            # nothing: that is a central that does not answer.
            with contextlib.suppress(zmq.Again):
                self._sock.send(hello, zmq.NOBLOCK)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._close_sockets()
                raise ConnectError(
                    f"module {self.name!r}: central at {self.address} did not answer within "
                    f"{timeout} s (is it running? start it with 'syndicate central')"
                )
            wait = min(remaining, P.HELLO_RETRY_S)
            retry = False
            while not retry and self._sock.poll(int(wait * 1000) + 1):
                frames = self._unbatch(self._sock.recv())
                for i, frame in enumerate(frames):
                    kind = frame[P.IDENT_LEN : P.PREFIX]
                    if kind == P.WELCOME:
                        self._peers = set(msgpack.unpackb(frame[P.PREFIX :])) - {self.name}
                        self._presence_known = self._presence
                        for later in frames[i + 1 :]:  # what came with the welcome, in order
                            self._frames.dispatch(later)
                        return
                    if kind == P.REFUSE:
                        # The holder of the name may be leaving (its goodbye is on another
                        # socket and can arrive after our hello) or dead and not yet swept (a
                        # dead process's connection closes at once: within a sweep or two):
                        # keep asking a moment before believing it.
                        now = time.monotonic()
                        refused_until = refused_until or now + P.GONE_SWEPT_S
                        if now < refused_until and now < deadline:
                            retry = True
                            break
                        self._close_sockets()
                        reason = frame[P.PREFIX :].decode(errors="replace")
                        raise ConnectError(f"module {self.name!r}: central refused: {reason}")
                    self._frames.dispatch(frame)  # presence of others, racing ahead

    def _close_sockets(self) -> None:
        self._close_direct()
        self._sock.close(0)

    def _close_direct(self) -> None:
        if self._direct is not None:
            self._direct.close()
        self._links.close()

    def close(self, wait: float = P.CLOSE_LINGER_S) -> None:
        """Leave the bus: tell central, stop the heartbeat, close the sockets. Idempotent.

        What was sent and is still queued (central takes a connection's frames at its own
        pace) goes first, the goodbye last: close waits up to ``wait`` seconds for
        central to acknowledge the goodbye while central is up, not at all while it is
        lost (what is held then is not delivered, and said so)."""
        if self._closed:
            return
        self._closed = True
        up = self._central_state == "up"
        if self._held:
            log.warning(
                "%s: closing with %d messages held for a central that is lost: not delivered",
                self.name,
                len(self._held),
            )
        try:
            self._batching = 0
            self._flush_out()
            self._sock.send(P.BYE + self._identity)  # behind all we sent, on one connection
        except zmq.ZMQError:
            up = False
        if up:
            # A process may exit as soon as this returns, and ZeroMQ would then drop what
            # is still queued for central (it takes a connection's frames at its own pace):
            # wait for central's word that the goodbye, so everything before it, is in.
            # Beating meanwhile, so that central does not take us for dead.
            # Not past central's loss (the heartbeat thread still watches it): a launcher
            # killed outright takes central with it, and every module must exit then too.
            deadline = time.monotonic() + wait
            while (left := deadline - time.monotonic()) > 0 and self._heartbeat.state != "lost":
                if not self._sock.poll(int(min(left, 0.1) * 1000) + 1):
                    continue
                frames = self._unbatch(self._sock.recv())
                if any(f[P.IDENT_LEN : P.PREFIX] == P.GONE for f in frames):
                    break
        self._close_direct()
        self._sock.close(linger=0)
        self._heartbeat.stop()

    def __enter__(self) -> Module:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------- messaging

    def _send(self, frame: bytes) -> None:
        if self._closed:
            raise IpcError(f"module {self.name!r} is closed")
        self._check_size(frame)
        if self._central_state != "up":
            self._hold(frame)
            return
        if self._batching and len(frame) < P.BATCH_BYTES:
            q = self._outq
            if not q:
                mods = getattr(_queued, "modules", None)
                if mods is None:
                    mods = _queued.modules = set()
                mods.add(self)
            q.append(frame)
            self._outq_bytes += len(frame)
            if len(q) >= P.BATCH_FRAMES or self._outq_bytes >= P.BATCH_BYTES:
                self._flush_out()
            return
        if self._outq:
            self._flush_out()
        self._send_frame(frame)

    def _check_size(self, frame: bytes) -> None:
        """Raise MessageError for a frame over the bus's limit."""
        if len(frame) > self.max_message_bytes:
            raise MessageError(
                f"module {self.name!r}: a message of {len(frame)} bytes is over the bus's "
                f"limit of {self.max_message_bytes} (ipc.protocol.MAX_MESSAGE_BYTES)"
            )

    def _hold(self, frame: bytes) -> None:
        if frame[:1] == P.IDLE:
            return  # stale by the time central is back: a fresh one follows the rejoin
        if len(self._held) >= P.HELD_MAX:
            self._held.popleft()
            self.held_dropped += 1
        self._held.append(frame)

    def _send_frame(self, frame: bytes) -> None:
        try:
            wire.send(self._sock, frame)
        except zmq.Again:
            raise IpcError(
                f"module {self.name!r}: central at {self.address} is not taking messages"
            ) from None

    def _flush_out(self) -> None:
        """Send what is queued: one frame, or one ``BATCH`` of them, in order."""
        q = self._outq
        if not q:
            return
        self._outq, self._outq_bytes = [], 0
        mods = getattr(_queued, "modules", None)
        if mods:
            mods.discard(self)
        if self._central_state != "up":  # lost meanwhile: held, as what is sent now is
            for frame in q:
                self._hold(frame)
            return
        self._send_frame(q[0] if len(q) == 1 else P.module_batch(self._identity, q))

    @contextlib.contextmanager
    def batch(self) -> Iterator[None]:
        """Send what this module sends inside the block as one frame, at the end.

        Handlers need none of this: what a module sends while it handles what arrived
        leaves together anyway, when it is done or about to wait. This is for sending
        outside the loop, such as a simulator's step: its clock tick, its poses and the
        quiescence wait that follows them go to central in one frame. Whatever waits
        inside the block (a query, :meth:`await_quiet`) sends what is queued first.
        """
        self._batching += 1
        try:
            yield
        finally:
            self._batching -= 1
            if not self._batching and not self._closed:
                self._flush_out()

    def _control(self, kind: bytes, body: bytes = b"") -> None:
        self._send(kind + self._identity + body)

    def _send_data(self, frame: bytes) -> None:
        """Send a data frame (a publish, query or reply): counted as sent once it is taken
        (sent, queued or held), so that one refused never unbalances quiescence."""
        self._send(frame)
        self._sent += 1

    def _header(self, query_id: int = 0) -> bytes:
        self._seq += 1
        sim = self.clock.now() if self._sim_clock else -1.0
        return P.pack_header(self._seq, time.time(), query_id, sim)

    def subscribe(
        self,
        msg_type: type,
        handler: Handler,
        *,
        queue_length: int | None = _KEEP,
        priority: int | None = _KEEP,
    ) -> None:
        """Call ``handler(msg, env)`` for every ``msg_type`` message (and query) that arrives.

        Subscribing the same handler again replaces it (it is still called
        once per message); a different handler is added beside the others.

        Args:
            msg_type: a class declared with :func:`ipc.message`.
            handler: called with the decoded message and its :class:`Envelope`.
                For a query, a non-None return value is sent as the reply.
            queue_length: most messages of this name kept waiting here; when
                full the oldest is dropped. None: unbounded (the default);
                1: only the newest. Queries are never dropped.
            priority: dispatch priority of this name here (higher first);
                default: the message type's declared priority.
        """
        spec = spec_of(msg_type)
        sub = self._subs.get(spec.topic)
        first = sub is None
        if sub is None:
            sub = self._subs[spec.topic] = _Subscription(spec, priority=spec.priority)
        if handler not in sub.handlers:
            sub.handlers += (handler,)
        if queue_length is not _KEEP:
            sub.queue_length = queue_length
        if priority is not _KEEP:
            sub.priority = spec.priority if priority is None else priority
        self._inbox.configure(spec.topic, sub.queue_length, sub.priority)
        self._inbox.configure(spec.topic + b"?", None, sub.priority)
        if self._direct is not None:  # only then: every queue costs each dispatch a look
            self._inbox.configure(spec.topic + b"!", None, sub.priority, counted=False)
        if first:
            self._control(P.SUB, spec.topic)

    def unsubscribe(self, msg_type: type, handler: Handler | None = None) -> None:
        """Remove ``handler`` (or every handler) for ``msg_type``; messages still queued are dropped
        when the last handler goes."""
        spec = spec_of(msg_type)
        sub = self._subs.get(spec.topic)
        if sub is None:
            return
        if handler is None:
            sub.handlers = ()
        else:
            sub.handlers = tuple(h for h in sub.handlers if h != handler)
        if not sub.handlers:
            del self._subs[spec.topic]
            self._inbox.forget(spec.topic)
            self._inbox.forget(spec.topic + b"?")
            for item in self._inbox.forget(spec.topic + b"!"):  # direct queries: told
                self._refuse_queued(item, f"does not handle {spec.name!r}")
            self._control(P.UNSUB, spec.topic)

    def publish(self, msg: Any, *, to: str | None = None) -> None:
        """Send ``msg`` to every module subscribed to its type (checked against the type first).

        Args:
            msg: the message.
            to: deliver only to this module (if it subscribes to the type);
                an extension of IPC for point-to-point traffic such as the
                executive's messages to one agent.

        Raises:
            MessageError: a field does not match its declared type.
        """
        spec = spec_of(msg)
        payload = spec.encode(msg)
        if not spec.hold and self._central_state != "up":
            self.stale_dropped += 1  # stale by the time central is back: not held
            return
        if to is None:
            self._send_data(
                P.PUB + self._identity + self._header() + spec.topic_field + b"\x00" + payload
            )
        else:
            self._send_data(
                P.data_frame(
                    P.PUB, self._identity, self._header(), spec.topic_field, to.encode(), payload
                )
            )

    def query_notify(
        self,
        msg: Any,
        handler: Callable[[Any, Envelope], None],
        *,
        to: str | None = None,
        timeout: float | None = None,
        on_error: Callable[[QueryError], None] | None = None,
        direct: bool = False,
    ) -> PendingQuery:
        """Ask without waiting: ``handler(reply, env)`` is called when the reply comes.

        Args:
            msg: the query message.
            handler: called with the reply (from the event loop).
            to: the module to ask; default: the first module that subscribed to the type.
            timeout: wall seconds; then ``on_error(QueryTimeout)`` is called.
            on_error: called with the :class:`QueryError` if the query fails
                (nobody handles it, the module asked is gone, timeout); default: log it.
            direct: ask on a direct connection where the module asked offers one, as
                :meth:`query` does. The first direct query of a message (and ``to``)
                waits for central's answer on where it goes (up to ``timeout``, at most
                2 s); later ones return at once.

        Raises:
            QueryError: asked directly, and central says it cannot be (not permitted,
                nobody handles it); through central, those come to ``on_error``.
            IpcError: ``direct`` on a module on a simulated clock or with CURVE keys.
        """
        spec = spec_of(msg)
        qid = next(self._query_ids)
        deadline = None if timeout is None else time.monotonic() + timeout
        if direct:
            route = self._direct_route(spec, to, 2.0 if timeout is None else timeout)
            if route is not None:
                pending = PendingQuery(qid, spec.name, route.name, handler, on_error, deadline)
                self._ask_directly(pending, spec, msg, route)
                return pending
        payload = spec.encode(msg)
        pending = PendingQuery(qid, spec.name, to, handler, on_error, deadline)
        header = self._header(qid)
        self._send_data(
            P.data_frame(
                P.QUERY, self._identity, header, spec.topic_field, (to or "").encode(), payload
            )
        )
        # Open once it is sent (a refused query raises above, and is not left waiting); its
        # reply can only be taken by a later step.
        self._pending[qid] = pending
        return pending

    def query(
        self, msg: Any, *, to: str | None = None, timeout: float = 5.0, direct: bool = False
    ) -> Any:
        """Ask and wait for the reply, servicing other handlers meanwhile.

        Args:
            msg: the query message.
            to: the module to ask; default: the first module that subscribed to the type.
            timeout: wall seconds to wait.
            direct: ask on a direct connection where the module asked offers one
                (:meth:`offer_direct`; two hops instead of four, outside central's
                quiescence counts: :mod:`ipc.direct`), else through central.

        Returns:
            The reply message.

        Raises:
            QueryTimeout: no reply in time (the text names the message and the module asked).
            QueryError: nobody handles the message, or the module asked is not connected
                (or, asked directly, left before it answered).
            IpcError: ``direct`` on a module on a simulated clock or with CURVE keys.
        """
        deadline = time.monotonic() + timeout  # asking central for a route counts too
        pending = self.query_notify(msg, _ignore, to=to, direct=direct)
        pending.handler = None
        try:
            while not pending.done:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    asked = pending.target or self.who_handles(pending.name) or "(nobody)"
                    raise QueryTimeout(
                        f"no reply to query {pending.name!r} from module {asked!r} "
                        f"within {timeout} s (asked by {self.name!r})"
                    )
                self._step(remaining, until=pending)
        finally:
            if not pending.done:  # timed out, or a handler raised (strict): not waited on
                self._pending.pop(pending.query_id, None)
                self._direct_pending.pop(pending.query_id, None)
        if pending.error is not None:
            raise pending.error
        return pending.reply

    def respond(self, env: Envelope, reply: Any) -> None:
        """Answer the query that ``env`` came with; only the asker receives it.

        May be called later than the handler (a delayed response).

        Raises:
            IpcError: ``env`` is not a query, or it has been answered already.
        """
        if not env.query_id:
            raise IpcError(f"{env.name!r} from {env.sender!r} is not a query; nothing to answer")
        if env.responded:
            raise IpcError(f"query {env.name!r} from {env.sender!r} has been answered already")
        spec = spec_of(reply)
        payload = spec.encode(reply)
        if env.direct:
            self._answer_directly(env, spec, payload)
            env.responded = True
            return
        header = self._header(env.query_id)
        self._send_data(
            P.data_frame(
                P.RESP, self._identity, header, spec.topic_field, env.sender.encode(), payload
            )
        )
        # Answered once the answer is taken (one refused for its size may be replaced).
        env.responded = True
        self._answering.pop((env.sender, env.query_id), None)

    # -------------------------------------------------------------- the loop

    def listen(self, timeout: float | None = 0.0) -> int:
        """Handle everything waiting (messages, timers, readers) and return.

        Waits up to ``timeout`` wall seconds for something to arrive when
        nothing is waiting (None: until something does).

        Returns:
            How many events were handled.
        """
        return self._step(timeout)

    def dispatch(self, until: Callable[[], bool] | None = None, poll: float = 0.05) -> None:
        """Run the event loop until :meth:`stop` is called (or ``until()`` is true)."""
        self._stopped = False
        while not self._stopped and not (until is not None and until()):
            self._step(poll)

    def stop(self) -> None:
        """Make :meth:`dispatch` return after the current event."""
        self._stopped = True

    def _step(self, timeout: float | None, until: PendingQuery | None = None) -> int:
        # What the handlers send is queued, and leaves as one frame before the wait or
        # at the end (batch()).
        self._batching += 1
        try:
            return self._step_batched(timeout, until)
        finally:
            self._batching -= 1
            if not self._batching and self._outq and not self._closed:
                self._flush_out()

    def _step_batched(self, timeout: float | None, until: PendingQuery | None) -> int:
        if (
            self._heartbeat.changes != self._central_seen
            or self._central_state in ("rejoining", "settling")
            or self._regrace is not None
        ):
            self._watch_central()
        n = self._timers.fire_due(self.clock.now())
        n += self._run_ready(until)
        if n == 0 and not self._stopped and not (until is not None and until.done):
            wait = self._wait_time(timeout)
            # Frames waiting are taken at once, and the module goes idle after them (below).
            if self._all_taken(until) and self._go_idle() == 1:
                n, wait = 1, 0.0  # the on_idle callbacks sent: back soon, to report idle
            # zmq takes a negative timeout as "forever": a deadline just passed is 0.
            ms = None if wait is None else max(0.0, wait) * 1000
            if ms != 0:
                _flush_thread()  # nothing waits on what this thread has not sent
            if self._readers:
                ready = dict(self._poller.poll(ms))
                if ready.pop(self._sock, 0):
                    self._drain()
                for source in ready:
                    handler = self._readers.get(source)
                    if handler is not None:
                        self._call(handler, source)
                        n += 1
            else:
                self._wait_frame(ms, until)
            n += self._run_ready(until)
            n += self._timers.fire_due(self.clock.now())
        if n and self._reports_wanted and self._all_taken(until) and not self._timer_due():
            # Handled all there was: idle now, as the next step would find (in lockstep
            # that step is one more per module and simulated step, for nothing else).
            self._go_idle()
        if self._pending:
            self._expire_queries()
        if self._demand_clock:
            self._update_clock()
        return n

    # ------------------------------------------------------------ central's presence

    @property
    def central_state(self) -> str:
        """Central as this module knows it: "up"; "lost" (no beat from it for
        ``ipc.protocol.CENTRAL_LOST_S``: what is sent is held, up to ``HELD_MAX`` frames);
        "rejoining" (a central is back, and this module is saying hello again); "settling"
        (welcomed and subscribed again: what was held goes ``REJOIN_SETTLE_S`` later, once
        the other modules have rejoined too)."""
        return self._central_state

    @property
    def frames(self) -> FrameRouter:
        """The frames central sends, routed by kind: a new kind of frame is one entry
        (``module.frames.add(kind, handler)``; :mod:`ipc.router`)."""
        return self._frames

    @property
    def held(self) -> int:
        """Frames held for central while it is lost."""
        return len(self._held)

    def on_central(self, handler: Callable[[str], None]) -> None:
        """Call ``handler(state)`` when central is lost ("lost") and when this module has
        rejoined it ("up"): its subscriptions renewed and what it held delivered."""
        self._central_handlers.append(handler)

    def _central_event(self, state: str) -> None:
        for h in list(self._central_handlers):
            self._events.append(lambda h=h: self._call(h, state))

    def _watch_central(self) -> None:
        beat = self._heartbeat
        if beat.changes != self._central_seen:
            self._central_seen = beat.changes
            if beat.closed != self._closed_seen:
                # The connection closed: central closed its end too, and forgot us. Its
                # counts begin afresh at our hello, as after a sweep.
                self._closed_seen, self._forgotten = beat.closed, True
            if beat.state == "lost" and self._central_state == "up":
                self._central_state = "lost"
                self._central_event("lost")
            elif beat.state == "back":
                beat.state = "up"
                if self._central_state == "up":
                    # Lost and back between two looks (a loaded machine): the loss, unseen
                    # here, still needs its rejoining (the new central knows none of ours).
                    self._central_state = "lost"
                    self._central_event("lost")
                if self._central_state == "lost":
                    self._start_rejoining()
        if self._central_state == "rejoining" and time.monotonic() >= self._rejoin_retry:
            # Repeated until welcomed: our subscription may not have reached it yet.
            self._rejoin_retry = time.monotonic() + P.HELLO_RETRY_S * 4
            with contextlib.suppress(zmq.Again):
                self._sock.send(self._rejoin_hello, zmq.NOBLOCK)
        if self._central_state == "settling" and time.monotonic() >= self._flush_at:
            self._flush_held()
        if self._regrace is not None and time.monotonic() >= self._regrace[0]:
            # Peers the new central has not heard from by now are gone.
            _, seen = self._regrace
            self._regrace = None
            for name in sorted(self._peers - seen):
                self._peers.discard(name)
                for h in list(self._disconnect_handlers):
                    self._events.append(lambda h=h, name=name: self._call(h, name))

    def _start_rejoining(self) -> None:
        self._central_state = "rejoining"
        self._rejoin_hello = self._hello_frame(fresh=self._forgotten)
        self._rejoin_retry = 0.0

    def _rejoined(self, welcome: bytes) -> None:
        """Welcomed by a central that came back: subscriptions renewed, the hold sent."""
        self._flush_out()  # held, as central is not up
        now = set(msgpack.unpackb(welcome)) - {self.name}
        self._regrace = (time.monotonic() + 2 * P.CENTRAL_LOST_S + 1.0, now)
        self._peers |= now
        for topic in self._subs:
            self._sock.send(P.SUB + self._identity + topic)
        if self._wake_sent is not None:
            self._sock.send(P.WAKE + self._identity + P.WAKE_AT.pack(self._wake_sent))
        if self._direct is not None:
            self._sock.send(P.DIRECT + self._identity + self._direct.endpoint.encode())
        if self._answering:
            # The new central never saw the queries we are still answering: without this,
            # it would take our replies to them for forgeries.
            claims = [[asker, qid] for asker, qid in self._answering]
            self._sock.send(P.ASKED + self._identity + msgpack.packb(claims))
        # A new central counts from here: what was sent before, but not held, it never saw.
        # Whether it is new is known for sure by the flush (its beats come by then).
        inbox = self._inbox  # (direct queries waiting there are outside the counts)
        consumed = self._handled + inbox.dropped + self._bad + len(inbox) - inbox.uncounted
        self._base_then = (self._sent - len(self._held), consumed)
        # What was held waits a moment more, for the other modules to rejoin and subscribe
        # (they heard central's return within a beat of us): sent now, it would find none.
        self._central_state = "settling"
        self._flush_at = time.monotonic() + P.REJOIN_SETTLE_S

    def _flush_held(self) -> None:
        beat = self._heartbeat
        joined = self._joined or beat.first_instance
        if self._forgotten or beat.instance != joined:
            # A central that restarted, or one that forgot us: its counts begin at our hello.
            self._base = self._base_then
        self._joined, self._forgotten = beat.instance, False
        self._reported = None
        held, self._held = self._held, deque()
        self._central_state = "up"
        for frame in held:
            self._sock.send(frame)
        log.warning(
            "%s: rejoined central (%d held messages sent, %d dropped)",
            self.name,
            len(held),
            self.held_dropped,
        )
        self._central_event("up")

    def hold_clock(self, hold: bool = True) -> None:
        """Keep an on-demand simulated clock taking every tick (``hold``), or stop keeping it
        (calls are counted: each True needs a False). Timers pending hold it anyway. On any
        other clock (the wall's) the holds are counted and change nothing."""
        self._clock_holds += 1 if hold else -1
        if self._clock_holds < 0:
            self._clock_holds = 0
            raise IpcError(f"{self.name}: hold_clock(False) without a hold")
        if self._demand_clock:
            self._update_clock()

    def hold_idle_while(self, busy: Callable[[], bool]) -> None:
        """Report this module idle only while ``busy()`` is false: for work a handler took
        on that leaves later, from the process's own loop (a TDL executive's agenda, which
        :class:`tdl.Executive` registers itself). The module waits as it would: the
        report goes once the loop has done the work and the module looks again.

        A lockstep step ends once every module has reported idle with counts that match
        central's (quiescence); work still queued here when the report went would leave in
        the next step or in this one, as the threads happened to run. ``busy`` is called
        whenever the module goes idle, so it must be cheap.
        """
        self._busy.append(busy)

    def on_idle(self, callback: Callable[[], object]) -> None:
        """Call ``callback()`` whenever this module has handled everything it received and
        is about to say so (its idle report): the place for decisions a process makes from
        its state rather than in a handler (a planner handing down the steps whose
        predecessors a handler just ended), so that what they send belongs to the same
        lockstep step as what caused it.

        What the callback sends or queues makes the module not idle yet: it is called again
        the next time. A callback that sends every time keeps the system from ever being
        quiet. It must not wait on the bus (no blocking :meth:`query`, no :meth:`listen`);
        an exception is logged and counted as a handler's is.
        """
        self._idlers.append(callback)

    def _all_taken(self, until: PendingQuery | None) -> bool:
        """Whether everything received is handled: nothing queued, nothing on the socket
        (and no blocking query waiting on its reply, which handles only that)."""
        return (
            until is None
            and not self._inbox
            and not self._events
            and not wire.more_waiting(self._sock)
        )

    def _timer_due(self) -> bool:
        deadline = self._timers.next_deadline()
        return deadline is not None and deadline <= self.clock.now()

    def _go_idle(self) -> int:
        """Everything received so far is consumed: run the on_idle callbacks and, unless
        they did something (1) or work holds it (2, :meth:`hold_idle_while`), say so for
        quiescence detection (0; the report goes only when the counts changed)."""
        if self._idlers and self._run_idlers():
            return 1
        if self._busy and any(busy() for busy in self._busy):
            return 2
        self._report_idle()
        return 0

    def _run_idlers(self) -> bool:
        """Run the on_idle callbacks; whether they sent or queued anything (work they leave
        for the process's loop is :meth:`hold_idle_while`'s, and waits as it would)."""
        sent = self._sent
        for callback in self._idlers:
            self._call(callback)
        return self._sent != sent or bool(self._inbox) or bool(self._events)

    def _wants_step(self) -> int:
        """What a step now would do, received or not (for :func:`ipc.serve`, which steps
        only the modules that are ready or want to): 2, work that one step settles (queued
        messages or events, a timer due, the clock to attach or detach, counts not yet
        reported idle, where anyone waits on them); 1, something to watch that may take a
        while (readers, central's state, a query past its deadline); 0, nothing. (A query
        waiting on its reply is not something to do: stepping every module with one open
        at every round was a third of the one-process placement's module steps.)"""
        if self._inbox or self._events:
            return 2
        deadline = self._timers.next_deadline()
        if deadline is not None and deadline <= self.clock.now():
            return 2
        if self._demand_clock and self._clock_wanted(deadline) != (self._clock_on, self._wake_sent):
            return 2
        if self._reports_wanted:
            counts = (
                self._sent - self._base[0],
                self._handled + self._inbox.dropped + self._bad - self._base[1],
            )
            if counts != self._reported:
                return 2
        if (
            self._readers
            or self._heartbeat.changes != self._central_seen
            or self._central_state != "up"
            or self._regrace is not None
        ):
            return 1
        if self._pending:
            now = time.monotonic()
            if any(p.deadline and now >= p.deadline for p in self._pending.values()):
                return 1
        return 0

    def _clock_wanted(self, deadline: float | None) -> tuple[bool, float | None]:
        """What an on-demand clock should take, with the next timer due at ``deadline``:
        every tick (held, or timers pending on a clock that is not the tick's), and the
        time to be woken at (the next timer's)."""
        if self._clock_holds > 0 or (deadline is not None and not self._wakeable):
            return True, None
        return False, deadline if self._wakeable else None

    def _update_clock(self) -> None:
        every, wake = self._clock_wanted(self._timers.next_deadline())
        if every != self._clock_on:
            self._clock_on = every
            if every:
                self.clock.attach(self)  # type: ignore[attr-defined]
            else:
                self.clock.detach(self)  # type: ignore[attr-defined]
        if wake != self._wake_sent:
            self._wake_sent = wake
            self._control(P.WAKE, P.WAKE_AT.pack(-1.0 if wake is None else wake))

    def _wait_time(self, timeout: float | None) -> float | None:
        wait = timeout
        deadline = self._timers.next_deadline()
        if deadline is not None:
            delay = self.clock.wall_delay(deadline)
            if delay is not None:
                wait = delay if wait is None else min(wait, delay)
        for p in self._pending.values():
            if p.deadline is not None:
                left = max(0.0, p.deadline - time.monotonic())
                wait = left if wait is None else min(wait, left)
        return wait

    def _wait_frame(self, ms: float | None, until: PendingQuery | None = None) -> None:
        """Wait up to ``ms`` milliseconds (None: until one comes) for a frame from central,
        and take what has arrived (see :meth:`_drain` for ``until``). A blocking receive
        with a timeout makes fewer system calls than a poll and then a receive (wire.py)."""
        timeout = -1 if ms is None else min(int(ms), _MAX_TIMEOUT_MS)
        if timeout != self._rcvtimeo:
            self._sock.setsockopt(zmq.RCVTIMEO, timeout)
            self._rcvtimeo = timeout
        try:
            frame = self._sock.recv()
        except zmq.Again:
            return
        self._drain(frame, until=until)

    def _drain(
        self, first: bytes | None = None, limit: int = 10_000, until: PendingQuery | None = None
    ) -> None:
        """Take what has arrived from central: ``first`` (a frame just received) or a frame,
        then, if the socket's events say more is waiting, the rest until a receive comes
        back empty (wire.py). If that first frame answered ``until`` (the reply a blocking
        :meth:`query` waits for), the rest waits for the next step: the query returns
        before anything else is handled either way (:meth:`_run_ready`), and the event
        check would delay its return by 2 us."""
        sock, on_frame = self._sock, self._frames.dispatch
        recv, noblock, batch = sock.recv, wire.NOBLOCK, P.BATCH
        for i in range(limit):
            if first is not None:
                frame, first = first, None
            else:
                try:
                    frame = recv(noblock)
                except zmq.Again:
                    break
            if frame[P.IDENT_LEN : P.PREFIX] == batch:
                for f in self._unbatch(frame):
                    on_frame(f)
            else:
                on_frame(frame)
            if i == 0 and ((until is not None and until.done) or not wire.more_waiting(sock)):
                break
        if self._inbox.canonical:
            self._inbox.sort_canonical()

    def _run_ready(self, until: PendingQuery | None) -> int:
        n = 0
        while self._events:
            self._events.popleft()()
            n += 1
        if until is not None and until.done:
            return n
        # Dispatch what is queued now; what arrives meanwhile waits for the next step.
        for _ in range(len(self._inbox)):
            item = self._inbox.pop()
            if item is None:
                break
            self._dispatch(item)
            n += 1
            while self._events:
                self._events.popleft()()
                n += 1
            if until is not None and until.done:
                break
        return n

    def _unbatch(self, frame: bytes) -> list[bytes]:
        try:
            return P.unbatch(frame)
        except ValueError as exc:
            self._on_bad_frame(exc)
            return []

    def _frame_table(self) -> dict[bytes, Callable[[bytes], None]]:
        """The frames central sends, by kind (:class:`ipc.router.FrameRouter`)."""
        answer = self._on_answer
        return {
            P.PUB: self._on_data,
            P.QUERY: self._on_data,
            P.RESP: self._on_resp,
            P.ERROR: self._on_error_frame,
            P.CONNECT: self._on_presence_notice,
            P.DISCONNECT: self._on_presence_notice,
            P.GONE: self._on_gone,
            P.REPORTS: self._on_reports,
            P.BEAT: lambda frame: None,  # its heartbeat thread hears it too, and acts on it
            P.WELCOME: self._on_welcome,
            P.REFUSE: self._on_refuse,
            P.PRESENCE: self._on_presence_answer,
            P.COUNTS: answer,
            P.WHO: answer,
            P.QUIET: answer,
            P.ROUTE: answer,
        }

    def _on_bad_frame(self, exc: Exception) -> None:
        self._bad += 1
        log.warning("%s: malformed frame from central dropped (%s)", self.name, exc)

    def _on_data(self, frame: bytes) -> None:  # a message or a query for a handler here
        kind = frame[P.IDENT_LEN : P.PREFIX]
        seq, sent_at, qid, topic, peer, payload = P.parse_data(frame)
        self._received += 1
        if self._observe is not None:
            self._observe(P.sim_time(frame))
        key = topic if kind == P.PUB else topic + b"?"
        if key == _TICK_TOPIC and self._wakeable and key not in self._subs:
            self._woken(payload)
        self._inbox.push(kind, key, peer.decode(), seq, sent_at, qid, payload, time.time())

    def _woken(self, payload: bytes) -> None:
        """A tick central woke us with (ipc/wakes.py): the clock takes it, as subscribed (the
        inbox then drops it, counted as consumed); its timers fire in this step."""
        try:
            tick = _TICK_SPEC.decode(payload)
        except MessageError:
            return  # dropped and counted all the same
        self.clock._on_tick(tick, None)  # type: ignore[attr-defined]

    def _on_resp(self, frame: bytes) -> None:
        seq, sent_at, qid, topic, peer, payload = P.parse_data(frame)
        self._received += 1
        if self._observe is not None:
            self._observe(P.sim_time(frame))
        self._on_reply(peer.decode(), seq, sent_at, qid, topic, payload)

    def _on_error_frame(self, frame: bytes) -> None:  # a query of ours that failed
        qid = int.from_bytes(frame[P.PREFIX : P.PREFIX + 8], "little", signed=True)
        text = frame[P.PREFIX + 8 :].decode()
        self._received += 1
        self._on_query_error(qid, QueryError(text))

    def _on_presence_notice(self, frame: bytes) -> None:  # a module joined or left
        name = frame[P.PREFIX :].decode()
        if name == self.name:
            return  # news of our own joining, or of a module that had our name
        handlers = self._connect_handlers
        if frame[P.IDENT_LEN : P.PREFIX] == P.CONNECT:
            if self._regrace is not None and name in self._peers:
                self._regrace[1].add(name)  # a peer rejoining, not a new one
                return
            self._peers.add(name)
        else:
            self._peers.discard(name)
            self._forget_direct(name)
            handlers = self._disconnect_handlers
        for h in list(handlers):
            self._events.append(lambda h=h, name=name: self._call(h, name))

    def _on_gone(self, frame: bytes) -> None:
        if self._central_state == "up":
            # Central gave up on us (no beat of ours reached it in time): what we send it
            # now it drops. Say hello again, holding meanwhile.
            why = frame[P.PREFIX :].decode(errors="replace")
            log.warning("%s: central took us for gone (%s); rejoining", self.name, why)
            self._forgotten = True
            self._start_rejoining()
            self._central_event("lost")

    def _on_reports(self, frame: bytes) -> None:
        wanted = frame[P.PREFIX :] == b"\x01"
        if wanted and not self._reports_wanted:
            self._reported = None  # turned on: report afresh, even if unchanged
        self._reports_wanted = wanted

    def _on_welcome(self, frame: bytes) -> None:
        if self._central_state in ("lost", "rejoining"):
            self._rejoined(frame[P.PREFIX :])
        else:
            self._on_answer(frame)

    def _on_refuse(self, frame: bytes) -> None:
        if self._central_state not in ("lost", "rejoining"):
            self._on_answer(frame)
            return
        log.error(
            "%s: the central that came back refused us: %s",
            self.name,
            frame[P.PREFIX :].decode(errors="replace"),
        )
        self._central_state = "lost"

    def _on_presence_answer(self, frame: bytes) -> None:  # the names connected when asked
        names = msgpack.unpackb(frame[P.PREFIX :])
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ValueError("a presence answer that is not a list of names")
        self._peers = set(names) - {self.name}
        self._presence_known = True
        self._replies[P.PRESENCE] = b""

    def _on_answer(self, frame: bytes) -> None:  # central's answer to something we asked
        self._replies[frame[P.IDENT_LEN : P.PREFIX]] = frame[P.PREFIX :]

    def _on_reply(
        self,
        peer: str,
        seq: int,
        sent_at: float,
        qid: int,
        topic: bytes,
        payload: bytes,
        counted: bool = True,
    ) -> None:
        """A reply to query ``qid`` (``counted``: it came through central, whose counts
        balance this module's)."""
        pending = self._pending.pop(qid, None)
        if pending is None:  # late reply to a query that timed out
            self._inbox.dropped += 1
            return
        cls = lookup(topic.decode(errors="replace"))
        try:
            if cls is None:
                raise MessageError(f"reply of unknown message type {topic!r}")
            reply = spec_of(cls).decode(payload)
        except MessageError as exc:
            if counted:  # (a direct reply is outside central's counts)
                self._bad += 1
            log.warning("%s: bad reply to %r from %r: %s", self.name, pending.name, peer, exc)
            pending.error = QueryError(f"bad reply to {pending.name!r} from {peer!r}: {exc}")
            pending.done = True
            self._fail_pending(pending)
            return
        if counted:
            self._handled += 1
        env = Envelope(spec_of(cls).name, peer, seq, sent_at, time.time(), qid)
        pending.reply, pending.envelope, pending.done = reply, env, True
        if pending.handler is not None:
            handler = pending.handler
            self._events.append(lambda: self._call(handler, reply, env))

    def _on_query_error(self, qid: int, error: QueryError, counted: bool = True) -> None:
        pending = self._pending.pop(qid, None)
        if counted:
            self._handled += 1
        if pending is None:
            return
        pending.error, pending.done = error, True
        self._fail_pending(pending)

    def _fail_pending(self, pending: PendingQuery) -> None:
        if pending.handler is None and pending.on_error is None:
            return  # a blocking query: query() raises it
        if pending.on_error is not None:
            on_error, error = pending.on_error, pending.error
            self._events.append(lambda: self._call(on_error, error))
        else:
            log.warning("%s: query %r failed: %s", self.name, pending.name, pending.error)

    def _expire_queries(self) -> None:
        now = time.monotonic()
        expired = [q for q, p in self._pending.items() if p.deadline and now >= p.deadline]
        for qid in expired:
            p = self._pending.pop(qid)
            self._direct_pending.pop(qid, None)
            p.done = True
            asked = p.target or "the first handler"
            p.error = QueryTimeout(
                f"no reply to query {p.name!r} from module {asked!r} (asked by {self.name!r})"
            )
            self._fail_pending(p)

    def _dispatch(self, item: Incoming) -> None:
        _, kind, topic, peer, seq, sent_at, query_id, payload, received_at = item
        direct = kind == DIRECT_QUERY  # outside central's counts (ipc/direct.py)
        is_query = direct or kind == P.QUERY
        sub = self._subs.get(topic[:-1] if is_query else topic)
        if sub is None:
            self._inbox.dropped += 1
            return
        try:
            msg = sub.spec.decode(payload)
        except MessageError as exc:
            # Said once per sender and type (a flood is not a flood of warnings); every one
            # is counted by its sender.
            bad = self._bad_from
            first = (peer, sub.spec.name) not in self._bad_said
            bad[peer] = bad.get(peer, 0) + 1
            if first and len(self._bad_said) < P.MAX_ANSWERING:
                self._bad_said.add((peer, sub.spec.name))
                log.warning("%s: dropped bad %r from %r: %s", self.name, sub.spec.name, peer, exc)
            if direct:
                self._refuse_queued(item, f"could not decode it: {exc}")
            else:
                self._bad += 1
            return
        env = Envelope(sub.spec.name, peer, seq, sent_at, received_at, query_id, direct=direct)
        if not direct:
            self._handled += 1
        if is_query and not direct:  # open until answered: a central that restarts is told
            answering = self._answering
            if len(answering) >= P.MAX_ANSWERING:
                del answering[next(iter(answering))]
            answering[peer, query_id] = None
        for handler in sub.handlers:
            result = self._call(handler, msg, env)
            if is_query and result is not None:
                if env.responded:
                    log.warning("%s: second reply to %r ignored", self.name, sub.spec.name)
                else:
                    self.respond(env, result)

    def _call(self, handler: Callable[..., Any], *args: Any) -> Any:
        try:
            return handler(*args)
        except Exception:
            self._errors += 1
            if self.strict:
                raise
            log.exception("%s: handler %r raised", self.name, handler)
            return None

    # ---------------------------------------------------------------- timers

    def add_timer(
        self,
        interval: float,
        handler: Callable[[Timer, float], None],
        *,
        count: int | None = None,
        delay: float | None = None,
    ) -> Timer:
        """Call ``handler(timer, now)`` every ``interval`` seconds of the module's clock.

        Args:
            interval: seconds between calls.
            count: how many calls (None: until cancelled; 1: a one-shot).
            delay: seconds before the first call (default: ``interval``).
        """
        timer = self._timers.add(self.clock.now(), interval, handler, count, delay)
        if self._demand_clock:
            self._update_clock()
        return timer

    def call_later(self, delay: float, handler: Callable[[Timer, float], None]) -> Timer:
        """A one-shot timer: ``handler(timer, now)`` once, ``delay`` seconds from now."""
        return self.add_timer(delay, handler, count=1)

    def remove_timer(self, timer: Timer) -> None:
        """Cancel a timer (same as ``timer.cancel()``)."""
        timer.cancel()

    # --------------------------------------------------------------- readers

    def add_reader(self, source: Any, handler: Callable[[Any], None]) -> None:
        """Service another ZeroMQ socket or file descriptor in this loop.

        ``handler(source)`` is called whenever ``source`` is readable; it must
        read from it (else it is called again at once).
        """
        if source in self._readers:
            self._poller.unregister(source)
        self._readers[source] = handler
        self._poller.register(source, zmq.POLLIN)

    def remove_reader(self, source: Any) -> None:
        """Stop servicing ``source``."""
        if self._readers.pop(source, None) is not None:
            self._poller.unregister(source)

    # -------------------------------------------------------------- presence

    def on_connect(self, handler: Callable[[str], None]) -> None:
        """Call ``handler(name)`` whenever another module connects (from now on: this
        module watches presence, see :meth:`watch_presence`)."""
        self._connect_handlers.append(handler)
        self.watch_presence(wait=False)

    def on_disconnect(self, handler: Callable[[str], None]) -> None:
        """Call ``handler(name)`` whenever another module leaves or dies (its connection
        closed, or unanswered for central's liveness period)."""
        self._disconnect_handlers.append(handler)
        self.watch_presence(wait=False)

    def is_connected(self, name: str) -> bool:
        """Whether a module of that name is on the bus (as far as this module has heard).
        The first call may wait for central's list of names (:meth:`watch_presence`)."""
        if name == self.name:
            return True
        self.watch_presence()
        return name in self._peers

    @property
    def peers(self) -> frozenset[str]:
        """The other modules on the bus (the first use may wait, as :meth:`is_connected`)."""
        self.watch_presence()
        return frozenset(self._peers)

    def watch_presence(self, wait: bool = True, timeout: float = 2.0) -> None:
        """Have central tell this module who connects and who leaves, from now on (and
        after any rejoin): only modules that watch are told, so that a fleet's joining
        does not cost the square of its size. ``Module(..., presence=True)`` watches from
        the start at no cost; the presence calls above start it themselves.

        Args:
            wait: wait (servicing this module) for the names connected now; otherwise
                they arrive with this module's next receive.
            timeout: wall seconds to wait for them.

        Raises:
            IpcError: ``wait`` and central did not answer within ``timeout``.
        """
        if self._presence_known:
            return
        asked = self._presence
        self._presence = True
        if self._central_state != "up":
            return  # the rejoin's hello asks for it
        if not wait:
            if not asked:
                self._control(P.PRESENCE, b"")
            return
        if self._ask_central(P.PRESENCE, b"", timeout) is None:
            raise IpcError(f"central at {self.address} did not answer a presence request")

    # ---------------------------------------------------------------- counts

    @property
    def refused_by_sender(self) -> dict[str, int]:
        """Messages dropped here because a field was not of its declared type or outside
        its declared range (:class:`ipc.Range`), by sender."""
        return dict(self._bad_from)

    @property
    def counts(self) -> Counts:
        """What this module has sent, received, handled, dropped and rejected."""
        return Counts(
            self._sent,
            self._received,
            self._handled,
            self._inbox.dropped,
            self._bad,
            self._errors,
        )

    def _report_idle(self, force: bool = False) -> None:
        if not (self._reports_wanted or force):
            return  # nobody waits on quiescence now (protocol.py, idle reports)
        # A direct query open here is a message in flight that central cannot see: the
        # report says one more sent than central has, so that quiescence waits for it.
        now = (
            self._sent - self._base[0] + (1 if self._direct_pending else 0),
            self._handled + self._inbox.dropped + self._bad - self._base[1],
        )
        if now != self._reported:
            self._reported = now
            self._control(P.IDLE, pack(list(now)))

    def _ask_central(self, kind: bytes, body: bytes, timeout: float) -> bytes | None:
        self._replies.pop(kind, None)
        self._control(kind, body)
        _flush_thread()
        deadline = time.monotonic() + timeout
        while kind not in self._replies:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            if self._sock.poll(int(remaining * 1000) + 1):
                self._drain()
        return self._replies.pop(kind)

    def system_counts(self, timeout: float = 2.0) -> dict[str, dict[str, int]]:
        """Ask central for every module's counts, as of its last idle report.

        Returns:
            ``{module: {"sent", "consumed", "accepted", "delivered"}}``, where
            ``sent``/``consumed`` are what the module reported and
            ``accepted``/``delivered`` what central counted from and to it.
            See :func:`ipc.quiescent`.
        """
        reply = self._ask_central(P.COUNTS, b"", timeout)
        if reply is None:
            raise IpcError(f"central at {self.address} did not answer a counts request")
        return msgpack.unpackb(reply)

    def await_quiet(self, timeout: float = 5.0) -> int:
        """Wait until the whole system is quiescent, servicing this module's handlers meanwhile.

        Quiescent: every module has consumed every data message delivered to it
        and central has received every one they sent, by their idle reports
        (termination detection by counting; see :func:`quiescent`). This is the
        barrier of the simulator's lockstep mode: it holds only if modules send
        only in reaction to messages (their timers on a simulated clock).

        Returns:
            How many events this module handled while waiting.

        Raises:
            IpcError: not quiescent within ``timeout`` wall seconds; the text names
                the modules whose counts do not balance.
        """
        self._quiet_token += 1
        token = msgpack.packb(self._quiet_token)
        self._replies.pop(P.QUIET, None)
        self._reported = None  # report now, even if unchanged
        with self.batch():  # with anything queued before it: one frame
            self._report_idle(force=True)
            self._control(P.QUIET, token)
        deadline = time.monotonic() + timeout
        n = 0
        while self._replies.get(P.QUIET) != token:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                table = self.system_counts()
                late = sorted(
                    name
                    for name, row in table.items()
                    if row["sent"] != row["accepted"] or row["consumed"] != row["delivered"]
                )
                raise IpcError(
                    f"{self.name}: the system is not quiescent after {timeout} s; "
                    f"waiting for {', '.join(late) or 'central'} ({table})"
                )
            n += self._step(min(remaining, 0.05))
        return n

    def who_handles(self, name: str, timeout: float = 0.5) -> str | None:
        """The module central would route a query of message ``name`` to, or None."""
        reply = self._ask_central(P.WHO, name.encode(), timeout)
        if reply is None:
            return None
        _, handler = msgpack.unpackb(reply)
        return handler or None


def _ignore(*_: Any) -> None:
    pass


def quiescent(table: dict[str, dict[str, int]]) -> bool:
    """Whether every message sent has been consumed, from a :meth:`Module.system_counts` table."""
    return all(
        row["sent"] == row["accepted"] and row["consumed"] == row["delivered"]
        for row in table.values()
    )
