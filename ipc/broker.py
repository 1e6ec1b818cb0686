"""Central: the broker every module connects to.

Run it as its own process (``syndicate central`` or ``python -m ipc.central``,
whose entry point is :mod:`ipc.central`)
or, for the one-process placement, in a thread (:meth:`Central.start`).

Central routes data messages (publish to subscribers, query to one handler,
reply to the asker only), tracks presence by heartbeat (a module that dies is
reported disconnected within a second), counts what it accepts from and
delivers to each module (for quiescence detection), and can record all
traffic. It never decodes payloads: that is the receivers' job, so its cost
per message does not grow with message size or type. Malformed frames are
counted and logged with their sender, and dropped.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import math
import os
import struct
import threading
import time
from collections import Counter, deque
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import msgpack
import zmq

from ipc import backlog as backlog_bounds
from ipc import protocol as P
from ipc import wire
from ipc.address import central_address
from ipc.auth import may_take, server_keys
from ipc.backlog import Backlogs
from ipc.direct import check_endpoint
from ipc.memory import give_back
from ipc.permissions import Permissions, Subject
from ipc.record import Recorder, open_recorder
from ipc.schema import spec_of
from ipc.wakes import Wakes
from ipc.zap import KeyAuthenticator

log = logging.getLogger("ipc.central")

_HWM = 100_000
# Frames taken from the socket before what they caused is sent (natural batching), and
# the most frames or bytes sent to one receiver as one batch.
_TAKE = 256
_BATCH_FRAMES = P.BATCH_FRAMES
_BATCH_BYTES = P.BATCH_BYTES
# Records kept for the idle moments of routing before they are written regardless.
_RECORD_BEHIND = 2000
# ZeroMQ's own queue to one receiver, in its messages (a batch is one): at most 10,000
# frames; beyond it central keeps a backlog (ipc.backlog).
_OUT_HWM = 10_000 // _BATCH_FRAMES
# Frames ZeroMQ queues here from one connection before it stops reading that connection
# (the sender then waits): a flood stays in the flooder's memory, not central's.
_IN_HWM = 1_000


def _loopback_or_local(address: str) -> bool:
    """Whether only this host can reach ``address`` (ipc://, inproc://, a loopback IP)."""
    if not address.startswith("tcp://"):
        return True
    host = address[len("tcp://") :].rpartition(":")[0].strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name, or *: any interface


_LOG_FIRST = 10  # malformed frames logged per sender before going quiet (still counted)
# Bounds on what peers can make central keep, whatever they send:
MAX_MESSAGE_BYTES = P.MAX_MESSAGE_BYTES  # a larger frame is refused by ZeroMQ, unread
MAX_TOKEN = 64  # bytes of a quiescence waiter's token
MAX_WAITERS = 1024  # quiescence waiters at once (a module's newer one replaces its older)
MAX_TOPICS_PER_MODULE = 4096
RECORDING_CLOSE_S = 90.0  # how long stop() waits for a recording to be written and closed
MAX_SUBJECT_RIGHTS = 100_000  # (sender, topic, subject) answers kept (then asked again)
TRIM_AFTER_CLOSES = 64  # connections closed before the memory they held is given back
TRIM_AGAIN_S = 2.0  # and once more this long after, for what libzmq freed meanwhile
MAX_OPEN_QUERIES = 100_000  # queries forwarded and not yet answered (the oldest forgotten)
_TICK = spec_of(P.ClockTick).topic  # the clock's tick: handed to the modules woken too


def _tick_time(frame: bytes, payload_at: int) -> float:
    """A clock tick's time (-inf if it has none: it wakes no one)."""
    try:
        t = msgpack.unpackb(frame[payload_at:])[0]
    except Exception:  # a malformed tick: its subscribers are told by their decoding
        return -math.inf
    return float(t) if isinstance(t, (int, float)) else -math.inf


UNREGISTERED = "<unregistered>"  # what central counts frames from unknown identities under


class Central:
    """The broker.

    Args:
        address: where to listen (see :func:`ipc.central_address`). A TCP port
            of 0 picks a free one (read :attr:`address` after).
        record: a file to record every data message and presence event to: MCAP
            if its name ends in ``.mcap`` (:mod:`ipc.mcap`), else ``.ipclog``
            (:mod:`ipc.record`); or an :class:`ipc.record.Recorder` made already (an
            :class:`ipc.mcap.McapRecorder` with annotators, one of the user's). An object
            with a ``write`` that is not a whole recorder is refused (TypeError).
        context: the ZeroMQ context (default: the process-wide instance;
            ``inproc://`` modules must share it).
        liveness: seconds a connection may answer no ping (libzmq's ZMTP heartbeats)
            before it is closed and its module declared gone.
        max_message_bytes: the largest frame taken; a larger one closes its sender's
            connection unread.
        insecure: allow an address other hosts can reach with nothing authenticating peers.
        permissions: who may send what (:class:`ipc.Permissions`); default: everyone all.
        keys: a key folder (:mod:`ipc.auth`): CURVE on, only its public keys let in, and
            each key may register only the module names it is named for.
        backlog, backlog_bytes: frames and bytes kept for one receiver whose socket is
            full, beyond ZeroMQ's own queue (:mod:`ipc.backlog`; 64 MB over all
            receivers); past them the receiver's oldest are dropped and counted
            (:attr:`dropped`), for it alone.
        also_at: further addresses to listen at, each like ``address`` (modules
            reach the same central at any of them): an ``inproc://`` one for the modules
            in central's own process beside an ``ipc://`` one for the others.
        unrecorded: names of messages routed but not recorded: those whose content another
            message recorded holds (a robot's own pose, an entry of the step's poses).

    Raises:
        zmq.ZMQError: the address is in use.
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        record: Recorder | str | Path | None = None,
        context: zmq.Context | None = None,
        liveness: float = P.LIVENESS_S,
        max_message_bytes: int = MAX_MESSAGE_BYTES,
        insecure: bool = False,
        permissions: Permissions | None = None,
        keys: str | Path | None = None,
        backlog: int = backlog_bounds.FRAMES,
        backlog_bytes: int = backlog_bounds.BYTES,
        unrecorded: Iterable[str] = (),
        also_at: tuple[str, ...] = (),
    ) -> None:
        address = central_address(address)
        for at in (address, *also_at):
            if keys is None and not insecure and not _loopback_or_local(at):
                # Anyone who can reach it could command the robots: a network-facing bind
                # needs CURVE (keys), or to be asked for without it.
                raise ValueError(
                    f"central address {at!r} is reachable from other hosts and nothing "
                    "authenticates its peers: bind a loopback address or ipc://, give it "
                    "keys (keys=DIR, --keys DIR: CURVE), or pass insecure=True (--insecure)"
                )
        self.keys = Path(keys) if keys is not None else None
        self._auth: KeyAuthenticator | None = None
        if self.keys is not None:
            if any(at.startswith("inproc://") for at in (address, *also_at)):
                raise ValueError("keys: CURVE is for tcp:// and ipc:// (inproc is one process)")
            public, secret = server_keys(self.keys)
            # A context of its own: its ZAP handler then answers for this central alone.
            self._ctx = zmq.Context()
            self._auth = KeyAuthenticator(self._ctx, self.keys)
            self._auth.start()
        else:
            self._ctx = context or zmq.Context.instance()
        self._sock = sock = self._ctx.socket(zmq.ROUTER)
        if self.keys is not None:
            sock.curve_publickey, sock.curve_secretkey = public, secret
            sock.curve_server = True
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.SNDHWM, _OUT_HWM)
        sock.setsockopt(zmq.RCVHWM, _IN_HWM)
        # A frame over the limit closes its sender's connection in ZeroMQ, before it is read.
        sock.setsockopt(zmq.MAXMSGSIZE, max_message_bytes)
        self.max_message_bytes = max_message_bytes
        # A full receiver makes send() fail with EAGAIN (and an unknown one EHOSTUNREACH)
        # instead of a silent drop: central keeps a backlog for that receiver alone.
        sock.setsockopt(zmq.ROUTER_MANDATORY, 1)
        # Liveness from libzmq: every connection pinged in its I/O thread, and one whose
        # peer answers nothing closed; the sweep finds a module whose connection is gone
        # (a send to it is then unroutable: ROUTER_MANDATORY).
        wire.zmtp_heartbeats(sock, liveness)
        # Connections closed, from libzmq's events: after a burst, the memory their buffers
        # held is given back (ipc/memory.py), or central stays at its peak for good.
        self._closes = sock.get_monitor_socket(zmq.EVENT_DISCONNECTED)
        self.connections_closed = 0
        self._forgotten = 0  # modules removed (their state freed)
        self._gone = 0  # closes and removals seen, and when the count last grew
        self._gone_at = 0.0
        self._gone_at_trim = 0
        self._trimmed_at = 0.0
        self._trim_again_at = math.inf
        self.address = self._bind(address)
        self.also_at = tuple(self._bind(at) for at in also_at)
        self.liveness = liveness
        self._recorder: Recorder | None
        if isinstance(record, Recorder):
            self._recorder = record
        elif hasattr(record, "write"):
            raise TypeError(
                f"record: {type(record).__name__} is not an ipc.record.Recorder (it needs "
                "write(kind, sender, topic, receivers, header, payload, at), close(), "
                "written, lost, error)"
            )
        else:
            self._recorder = open_recorder(record) if record else None
        # What was routed and is still to be recorded, each with when it was routed.
        self._unrecorded: deque[tuple[Any, ...]] = deque()

        self._names: dict[bytes, bytes] = {}  # identity -> module name
        self._peer_fields: dict[bytes, bytes] = {}  # identity -> length-prefixed name
        self._ids: dict[bytes, bytes] = {}  # module name -> identity
        self._subs: dict[bytes, list[bytes]] = {}  # topic -> identities, in subscription order
        self._topics: Counter[bytes] = Counter()  # identity -> how many topics it subscribes
        self._last_seen: dict[bytes, float] = {}
        self._accepted: Counter[bytes] = Counter()
        self._delivered: Counter[bytes] = Counter()
        self._reported: dict[bytes, tuple[int, int]] = {}
        # Quiescence kept incrementally: the modules whose counts moved since the last
        # check, and those whose report does not balance central's counts. A full pass
        # over every module for every frame made a step's cost grow with the square of
        # the fleet.
        self._dirty: set[bytes] = set()
        self._unbalanced: set[bytes] = set()
        self._quiet_waiters: list[tuple[bytes, bytes]] = []
        # Identity -> the endpoint it answers queries at directly (ipc/direct.py).
        self._direct: dict[bytes, bytes] = {}
        # (asker's name, query id) -> the one module asked: only it may answer.
        self._asked: dict[tuple[bytes, int], bytes] = {}
        self._welcomed_at: dict[bytes, float] = {}  # ident -> when it (re)joined this central
        # Who is told of connects and disconnects: those that asked (telling everyone of
        # everyone made a fleet's joining cost the square of its size); and who asked
        # direct routes to whom, to be told when that one goes.
        self._watchers: set[bytes] = set()
        self._routed: dict[bytes, set[bytes]] = {}  # responder -> askers given its route
        # Per receiver (routing id), what its full socket could not take yet, in order;
        # each entry: the frame and whether it was counted as delivered (a data message).
        self._backlog = Backlogs(backlog, backlog_bytes)
        self.instance = os.urandom(8)  # told to modules in beats: a restart is a new one
        self._next_beat = 0.0
        self.bad: Counter[str] = Counter()  # malformed frames by sender
        self.forged: Counter[str] = Counter()  # frames claiming another's identity, by sender
        self.refused: Counter[str] = Counter()  # messages its permissions refused, by sender
        self.batches: Counter[str] = Counter()  # batches received, by sender
        self.batched: Counter[str] = Counter()  # the frames they held, by sender
        self._refusals_logged: Counter[tuple[str, str]] = Counter()
        self.permissions = permissions
        restricted = permissions.restricted if permissions else {}
        self._restricted = {t.encode() for t in restricted}
        self._rights: dict[bytes, dict[bytes, bool]] = {}  # ident -> restricted topic -> may
        # Topics whose messages are for a subject, and what each sender may send for whom.
        self._subjects = {
            t.encode(): s for t, s in (permissions.subjects if permissions else {}).items()
        }
        self._subject_rights: dict[tuple[bytes, bytes, str], bool] = {}
        self._main_seen: set[bytes] = set()  # modules whose own socket's hello came
        self._beat_rids: dict[bytes, bytes] = {}  # a module's latest heartbeat socket
        self._clock_name = permissions.clock.encode() if permissions and permissions.clock else None
        # The latest simulated time the clock's source sent; clocks start at 0 (SimClock).
        self._clock_time = 0.0
        self._key_name = ""  # the key of the hello being handled (CURVE on)
        self.dropped: Counter[str] = Counter()  # messages central could not deliver, by receiver
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # Per receiver (routing id), what this pass over the arrivals has for it (_send).
        self._out: dict[bytes, list[tuple[bytes, bool]]] = {}
        # Whether modules are to send idle reports, and until when (protocol.py). With a
        # clock (a lockstep system's), from the start: its barrier waits every step.
        self._reports = self._clock_name is not None
        self._reports_until = time.monotonic() + P.REPORTS_HOLD_S
        self._handlers = {
            P.PUB: self._on_pub,
            P.QUERY: self._on_query,
            P.RESP: self._on_resp,
            P.SUB: self._on_sub,
            P.UNSUB: self._on_unsub,
            P.IDLE: self._on_idle,
            P.COUNTS: self._on_counts,
            P.WHO: self._on_who,
            P.QUIET: self._on_quiet,
            P.BYE: self._on_bye,
            P.ASKED: self._on_asked,
            P.DIRECT: self._on_direct,
            P.ROUTE: self._on_route,
            P.COPY: self._on_copy,
            P.PRESENCE: self._on_presence,
            P.WAKE: self._on_wake,
        }
        self._wakes = Wakes()  # modules asleep until a simulated time (ipc/wakes.py)
        # Published but not recorded: what another message recorded holds (a robot's own
        # pose, an entry of the step's poses), which would multiply the recording.
        self._unrecorded_topics = {t.encode() for t in unrecorded}

    def _bind(self, address: str) -> str:
        try:
            if address.startswith("tcp://") and address.endswith(":0"):
                host = address[len("tcp://") : -2]
                port = self._sock.bind_to_random_port(f"tcp://{host}")
                return f"tcp://{host}:{port}"
            self._sock.bind(address)
        except zmq.ZMQError:
            self._close_sockets()
            raise
        return address

    # ----------------------------------------------------------- running

    def run(self) -> None:
        """Serve until :meth:`stop` is called (or the process is signalled)."""
        sock, on_frame = self._sock, self._on_frame
        recv = sock.recv
        curve = self.keys is not None
        resp = P.RESP
        next_sweep = time.monotonic() + P.SWEEP_PERIOD_S
        timeout = -2
        try:
            while not self._stop.is_set():
                # A backlog is retried every millisecond: ZeroMQ cannot say which
                # receiver's queue has room again.
                wait = 1 if self._backlog else int(P.SWEEP_PERIOD_S * 1000)
                if wait != timeout:
                    sock.setsockopt(zmq.RCVTIMEO, wait)
                    timeout = wait
                # Everything that has arrived (up to a bound) is taken before anything
                # is sent, so that what goes to one receiver leaves as one frame
                # (protocol.py, batching). The first receive blocks; after it the
                # socket's events say whether more is waiting, and if so the rest is
                # read without asking again, until a receive comes back empty (wire.py).
                with contextlib.suppress(zmq.Again):
                    flags = 0
                    for i in range(_TAKE):
                        part = recv(flags, copy=not curve)
                        last = recv(copy=False)  # a Frame: its `more` is cheaper to read
                        rid = part if not curve else part.bytes
                        if last.more:  # not ours: a frame is one part
                            while last.more:
                                last = recv(copy=False)
                            rid = b""
                        frame = last.bytes
                        if curve and frame[:1] == P.HELLO:
                            # The key's name (our ZAP handler's User-Id) for the hello's check.
                            self._key_name = part.get("User-Id")
                        on_frame(rid, frame)
                        if i == 0:
                            if frame[:1] == resp and self._out:
                                # A reply goes at once: its asker waits on it alone, and
                                # handles it before anything else of this pass either way
                                # (its reply before its queue), so batching it buys nothing
                                # and the event check below would delay it by 2 us.
                                self._flush_out()
                            if not wire.more_waiting(sock):
                                break
                            flags = wire.NOBLOCK
                if self._backlog:
                    self._flush_backlog()
                now = time.monotonic()
                if now >= next_sweep:
                    self._sweep(now)
                    next_sweep = now + P.SWEEP_PERIOD_S
                if self._quiet_waiters and self.quiescent():
                    waiters, self._quiet_waiters = self._quiet_waiters, []
                    for ident, token in waiters:
                        self._send(ident + P.QUIET + token)
                if self._out:
                    self._flush_out()
                if self._unrecorded:
                    self._write_records()
        finally:
            self._close()

    def start(self) -> Central:
        """Serve from a background thread (for the one-process placement and tests).

        Raises:
            RuntimeError: it serves already (``with Central(...)`` starts it too).
        """
        if self._thread is not None:
            raise RuntimeError(f"central at {self.address} is serving already")
        self._thread = threading.Thread(target=self.run, name="ipc-central", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving; with :meth:`start`, waits for the thread to end."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            # A recording is closed on the way out: its writer may have a backlog to write.
            self._thread.join(timeout=5.0 if self._recorder is None else RECORDING_CLOSE_S)

    def __enter__(self) -> Central:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close_sockets(self) -> None:
        self._sock.disable_monitor()
        self._closes.close(0)
        self._sock.close(0)

    def _close(self) -> None:
        if self._out:
            self._flush_out()
        if self._unrecorded:
            self._write_records(all_of_them=True)
        self._close_sockets()
        if self._auth is not None:
            self._auth.stop()
            self._ctx.term()
        for at in (self.address, *self.also_at):
            if at.startswith("ipc://"):
                # libzmq leaves Unix socket files behind; they are ours to remove.
                Path(at[len("ipc://") :]).unlink(missing_ok=True)
        if self._recorder is not None:
            self._recorder.close()
            # The last word on the recording, for whoever runs us (syndicate's launcher
            # reads it: a recording that lost anything fails the run).
            rec = self._recorder
            log.warning(
                "central: recording closed: %d messages, %d lost%s",
                rec.written,
                rec.lost,
                f"; failed: {rec.error}" if rec.error else "",
            )

    @property
    def modules(self) -> list[str]:
        """Names of the connected modules."""
        return sorted(n.decode() for n in self._ids)

    # ---------------------------------------------------------- frames

    def _on_frame(self, rid: bytes, frame: bytes) -> None:
        kind = frame[:1]
        ident = frame[1 : P.PREFIX]
        try:
            if len(frame) < P.PREFIX:
                raise ValueError(f"frame of {len(frame)} bytes is too short")
            # The identity field must be the connection's own (or, for beats and the
            # hellos sent with them, the heartbeat socket's): no frame speaks for another.
            if rid != ident and (kind not in (P.BEAT, P.HELLO) or not P.is_beat_id(rid, ident)):
                ident = rid[: P.IDENT_LEN]
                self.forged[self._names.get(ident, b"").decode() or UNREGISTERED] += 1
                raise ValueError("frame claims an identity not its connection's")
            if kind == P.BEAT:
                if len(frame) != P.PREFIX:
                    raise ValueError("heartbeat of the wrong length")
                # A beat from an unknown id is benign: a module central gave up on.
                if ident in self._names:
                    self._last_seen[ident] = time.monotonic()
                    if rid != ident:  # its heartbeat socket: beats go to the latest one
                        self._beat_rids[ident] = rid
                return
            if kind == P.HELLO:
                if self._on_hello(ident, frame[P.PREFIX :]):  # welcomed, not refused
                    if rid == ident:  # on its own socket: that connection is there to probe
                        self._main_seen.add(ident)
                    else:
                        self._beat_rids[ident] = rid
                return
            if ident not in self._names:
                raise ValueError("frame from a module that has not said hello")
            if kind == P.BATCH:
                self._on_batch(rid, frame)
                return
            handler = self._handlers.get(kind)
            if handler is None:
                raise ValueError(f"unknown frame kind {kind!r}")
            self._last_seen[ident] = time.monotonic()
            handler(ident, frame)
        except (
            ValueError,
            TypeError,
            struct.error,
            UnicodeDecodeError,
            msgpack.UnpackException,
        ) as exc:
            self._count_bad(ident, exc)
        except Exception as exc:  # no frame may take the bus down: counted, dropped
            self._count_bad(ident, exc)

    def _on_batch(self, rid: bytes, frame: bytes) -> None:
        """A module's batch: each frame it holds taken as if it had come alone."""
        frames = P.batched_frames(frame[P.PREFIX :])
        if len(frames) > _BATCH_FRAMES:
            raise ValueError(f"a batch of {len(frames)} frames (at most {_BATCH_FRAMES})")
        sender = self._names[rid[: P.IDENT_LEN]].decode()
        self.batches[sender] += 1
        self.batched[sender] += len(frames)
        for inner in frames:
            if inner[:1] in (P.BATCH, P.HELLO, P.BEAT):
                self._count_bad(rid[: P.IDENT_LEN], ValueError(f"{inner[:1]!r} in a batch"))
            else:
                self._on_frame(rid, inner)

    def _count_bad(self, ident: bytes, exc: Exception) -> None:
        # Unknown identities are counted together: random ones cannot grow the table.
        sender = self._names.get(ident, b"").decode(errors="replace") or UNREGISTERED
        self.bad[sender] += 1
        n = self.bad[sender]
        if n <= _LOG_FIRST or n % 1000 == 0:
            log.warning("central: malformed frame from %s dropped (%s; %d so far)", sender, exc, n)

    def _send(self, frame: bytes, rid: bytes | None = None) -> None:
        """Queue the control frame ``frame`` (it starts with its receiver's identity) for the
        connection ``rid`` (default: that identity's); see :meth:`_queue`."""
        self._queue(rid or frame[: P.IDENT_LEN], frame, False)

    def _queue(self, rid: bytes, frame: bytes, counted: bool) -> None:
        """Queue ``frame`` for the connection ``rid`` (``counted``: a data message, counted as
        delivered); sent by :meth:`_flush_out`, with whatever else this pass over the
        arrivals has for the same receiver."""
        out = self._out.get(rid)
        if out is None:
            self._out[rid] = [(frame, counted)]
        else:
            out.append((frame, counted))
            if len(out) >= _BATCH_FRAMES:
                self._send_now(rid, self._out.pop(rid))

    def _flush_out(self) -> None:
        out, self._out = self._out, {}
        for rid, items in out.items():
            self._send_now(rid, items)

    def _send_now(self, rid: bytes, items: list[tuple[bytes, bool]]) -> None:
        """Send ``items`` (frames, and whether each was counted as delivered) to ``rid``: one
        frame, or one batch of them; a full receiver's wait in its backlog, in order."""
        if rid not in self._backlog:
            if len(items) == 1:
                frame = items[0][0]
            else:
                frames = [f for f, _ in items]
                if sum(map(len, frames)) > _BATCH_BYTES:
                    for item in items:  # large frames go one by one
                        self._send_now(rid, [item])
                    return
                frame = P.batch(rid[: P.IDENT_LEN], frames)
            try:
                wire.send_to(self._sock, rid, frame)
                return
            except zmq.Again:
                pass
            except zmq.ZMQError:  # EHOSTUNREACH: not connected (gone, or not yet)
                for _frame, counted in items:
                    if counted:  # never consumed: quiescence must not wait for it
                        self._delivered[rid[: P.IDENT_LEN]] -= 1
                        self._dirty.add(rid[: P.IDENT_LEN])
                return
        # IPC's queue length: past its bounds the receiver's oldest are dropped, for it alone.
        for frame, counted in items:
            for was_counted in self._backlog.push(rid, frame, counted):
                self._count_dropped(rid[: P.IDENT_LEN], was_counted)

    def _count_dropped(self, ident: bytes, counted: bool) -> None:
        if counted:  # never consumed now: quiescence must not wait for it
            self._delivered[ident] -= 1
            self._dirty.add(ident)
        name = self._names.get(ident, ident.hex().encode()).decode(errors="replace")
        self.dropped[name] += 1
        if self.dropped[name] <= _LOG_FIRST or self.dropped[name] % 1000 == 0:
            log.warning("central: message to %s dropped (it is not reading)", name)

    def _flush_backlog(self) -> None:
        sock = self._sock

        def send(rid: bytes, frame: bytes) -> None:
            wire.send_to(sock, rid, frame)

        for rid, flags in self._backlog.flush(send).items():  # receivers gone meanwhile
            for counted in flags:
                self._count_dropped(rid[: P.IDENT_LEN], counted)

    def _deliver(self, frame: bytes) -> None:
        ident = frame[: P.IDENT_LEN]
        self._queue(ident, frame, True)
        self._delivered[ident] += 1
        self._dirty.add(ident)

    def _broadcast(self, kind: bytes, body: bytes, to: Iterable[bytes] | None = None) -> None:
        """Send ``kind + body`` to every module (or those ``to``)."""
        frame = P.BROADCAST + kind + body
        for ident in self._names if to is None else to:
            self._send(frame, ident)

    def _on_presence(self, ident: bytes, frame: bytes) -> None:
        self._watchers.add(ident)
        self._send(ident + P.PRESENCE + msgpack.packb([n.decode() for n in self._ids]))

    def _on_hello(self, ident: bytes, body: bytes) -> bool:
        """Register (or welcome back) the module ``ident``; False: refused."""
        name, _info = msgpack.unpackb(body)
        if not isinstance(name, str) or not name:
            raise ValueError(f"bad module name {name!r}")
        name_b = name.encode()
        peer = P.short(name_b, "module name")  # checked before anything is stored
        if self.keys is not None and not may_take(self._key_name, name):
            self._send(
                ident
                + P.REFUSE
                + f"the key {self._key_name!r} may not take the name {name!r}".encode()
            )
            return False
        holder = self._ids.get(name_b)
        if holder is not None and holder != ident:
            self._send(ident + P.REFUSE + b"module name '%s' is already in use" % name_b)
            return False
        info = _info if isinstance(_info, dict) else {}
        if holder is not None and info.get("fresh"):
            # It took us for lost (its connection to us closed: we stalled) and rejoins: it
            # counts afresh from this hello, and re-claims the queries it is answering, as
            # a module we had forgotten would.
            for counter in (self._accepted, self._delivered):
                counter.pop(ident, None)
            self._reported.pop(ident, None)
            self._welcomed_at[ident] = time.monotonic()
        if holder is None:
            self._broadcast(P.CONNECT, name_b, self._watchers)
            self._names[ident], self._ids[name_b] = name_b, ident
            self._peer_fields[ident] = peer
            self._welcomed_at[ident] = time.monotonic()
            self._record("connect", name_b, b"", [])
            log.info("central: %s connected", name)
        self._last_seen[ident] = time.monotonic()
        if info.get("presence"):
            self._watchers.add(ident)
        names = [n.decode() for n in self._ids] if ident in self._watchers else []
        self._send(ident + P.WELCOME + msgpack.packb(names))
        if self._reports:
            self._send(ident + P.REPORTS + b"\x01")
        return True

    def _on_bye(self, ident: bytes, frame: bytes) -> None:
        # The goodbye is last on its connection: all the module sent is here. Say so; its
        # close waits for this before the process may exit.
        self._send(ident + P.GONE + b"left")
        self._remove(ident, "left")

    def _remove(self, ident: bytes, why: str) -> None:
        name = self._names.pop(ident, None)
        if name is None:
            return
        self._forgotten += 1
        self._ids.pop(name, None)
        self._peer_fields.pop(ident, None)
        self._last_seen.pop(ident, None)
        for topic, idents in list(self._subs.items()):
            if ident in idents:
                idents.remove(ident)
                if not idents:
                    del self._subs[topic]
        self._topics.pop(ident, None)
        self._wakes.forget(ident)
        self._quiet_waiters = [w for w in self._quiet_waiters if w[0] != ident]
        for counter in (self._accepted, self._delivered):
            counter.pop(ident, None)
        self._reported.pop(ident, None)
        self._dirty.discard(ident)
        self._unbalanced.discard(ident)
        self._backlog.forget(ident)
        self._rights.pop(ident, None)
        self._main_seen.discard(ident)
        self._beat_rids.pop(ident, None)
        if self._subject_rights:
            self._subject_rights = {k: v for k, v in self._subject_rights.items() if k[0] != ident}
        self._welcomed_at.pop(ident, None)
        self._direct.pop(ident, None)
        self._watchers.discard(ident)
        told = self._watchers | self._routed.pop(ident, set())
        for askers in self._routed.values():
            askers.discard(ident)
        for key in [k for k in self._refusals_logged if k[0] == name.decode()]:
            del self._refusals_logged[key]
        if why != "left":  # it may be alive and only slow: tell it, so that it rejoins
            self._send(ident + P.GONE + why.encode())
        self._broadcast(P.DISCONNECT, name, told)
        self._record("disconnect", name, b"", [])
        log.info("central: %s disconnected (%s)", name.decode(), why)

    def _sweep(self, now: float) -> None:
        if now >= self._next_beat:
            # To each module's heartbeat socket; a full one is skipped (beats are not kept).
            self._next_beat = now + P.HEARTBEAT_PERIOD_S
            beat = P.BEAT + self.instance
            closed = []
            main_seen = self._main_seen
            for ident in self._names:
                beat_rid = self._beat_rids.get(ident) or P.beat_id(ident)
                with contextlib.suppress(zmq.ZMQError):  # full or gone: beats are not kept
                    self._sock.send(beat_rid, zmq.SNDMORE | zmq.NOBLOCK)
                    self._sock.send(ident + beat, zmq.NOBLOCK)
                # And to its own socket: unroutable once libzmq has closed that connection
                # (its process gone, or frozen: its pings unanswered), whatever its Python
                # threads are doing. A full queue is a live one. (A module that came back
                # by its heartbeat socket's hello is probed once its own has spoken.)
                if ident not in main_seen:
                    continue
                try:
                    self._sock.send(ident, zmq.SNDMORE | zmq.NOBLOCK)
                    self._sock.send(ident + beat, zmq.NOBLOCK)
                except zmq.ZMQError as exc:
                    if exc.errno == zmq.EHOSTUNREACH:
                        closed.append(ident)
            for ident in closed:
                self._remove(ident, f"its connection closed (no answer for {self.liveness} s)")
        self._give_back_after_closes(now)
        if self._reports and now > self._reports_until and not self._quiet_waiters:
            self._reports = False  # nobody waits on them: modules stop sending them
            self._broadcast(P.REPORTS, b"\x00")
        # Liveness is libzmq's (_on_closed); this only gives up on a module whose
        # connection lives on but that has said nothing at all for a long time.
        for ident, seen in list(self._last_seen.items()):
            if now - seen > P.SILENT_S:
                self._remove(ident, f"silent for {P.SILENT_S:g} s")

    def _give_back_after_closes(self, now: float) -> None:
        """Count the connections libzmq closed and the modules forgotten since the last
        sweep; once :data:`TRIM_AFTER_CLOSES` of them have come and the burst has settled
        (nothing more for half a second, or 5 s since the last trim in a steady stream),
        give the freed memory back. A module's state is freed when it is forgotten, which
        may be a sweep after its connection closed: a trim at the close alone came too
        early. At most once a second: a trim of a large heap takes milliseconds."""
        while True:
            try:
                self._closes.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                break
            self.connections_closed += 1
        gone = self.connections_closed + self._forgotten
        if gone != self._gone:
            self._gone, self._gone_at = gone, now
        since = now - self._trimmed_at
        settled = now - self._gone_at >= 0.5 or since >= 5.0
        if gone - self._gone_at_trim >= TRIM_AFTER_CLOSES and since >= 1.0 and settled:
            self._gone_at_trim, self._trimmed_at = gone, now
            self._trim_again_at = now + TRIM_AGAIN_S
            give_back()
        elif now >= self._trim_again_at:
            # libzmq's I/O thread frees a closed connection's pipes on its own time, after
            # it said the connection closed: once more, when that is surely done.
            self._trim_again_at = math.inf
            give_back()

    def _on_sub(self, ident: bytes, frame: bytes) -> None:
        topic = frame[P.PREFIX :]
        if not 0 < len(topic) <= 255:
            raise ValueError(f"a topic of {len(topic)} bytes (1 to 255)")
        idents = self._subs.get(topic)
        if idents is None or ident not in idents:
            if self._topics[ident] >= MAX_TOPICS_PER_MODULE:
                raise ValueError(f"more than {MAX_TOPICS_PER_MODULE} subscriptions")
            self._topics[ident] += 1
            self._subs.setdefault(topic, []).append(ident)

    def _on_wake(self, ident: bytes, frame: bytes) -> None:
        if len(frame) != P.PREFIX + P.WAKE_AT.size:
            raise ValueError(f"a wake-up of {len(frame) - P.PREFIX} bytes (8)")
        (at,) = P.WAKE_AT.unpack_from(frame, P.PREFIX)
        if math.isnan(at):
            raise ValueError("a wake-up at no time (NaN)")
        self._wakes.set(ident, at if at >= 0 else None)

    def _on_unsub(self, ident: bytes, frame: bytes) -> None:
        topic = frame[P.PREFIX :]
        idents = self._subs.get(topic, [])
        if ident in idents:
            idents.remove(ident)
            self._topics[ident] -= 1
            if not idents:
                del self._subs[topic]

    def _forward(
        self, kind: bytes, ident: bytes, frame: bytes, dests: list[bytes], start: int, end: int
    ) -> None:
        """Deliver a data frame to ``dests`` with the sender in its peer field
        (``start``/``end``: where the frame's peer field is)."""
        body = kind + frame[P.PREFIX : start] + self._peer_fields[ident] + frame[end:]
        delivered, dirty = self._delivered, self._dirty
        for d in dests:  # _deliver's, with the receiver's identity known: the hot path
            self._queue(d, d + body, True)
            delivered[d] += 1
            dirty.add(d)

    def _permitted(self, ident: bytes, topic: bytes) -> bool:
        """Whether the permissions let ``ident`` send ``topic`` (counted if not)."""
        if topic in self._restricted:
            rights = self._rights.setdefault(ident, {})
            may = rights.get(topic)
            if may is None:
                assert self.permissions is not None
                may = self.permissions.allows(self._names[ident].decode(), topic.decode())
                rights[topic] = may
            if not may:
                return self._refuse(ident, f"may not send {topic.decode()!r}")
        return True

    def _may_send(self, ident: bytes, topic: bytes, frame: bytes, payload_at: int) -> bool:
        """Whether the permissions let ``ident`` send this data frame (counted if not)."""
        if not self._permitted(ident, topic):
            return False
        subject = self._subjects.get(topic)
        if subject is not None and not self._for_own(ident, topic, frame, payload_at, subject):
            return False
        if self._clock_name is not None:
            sim = P.sim_time(frame)
            if self._names[ident] == self._clock_name:
                self._clock_time = max(self._clock_time, sim)
            elif sim > self._clock_time:
                return self._refuse(ident, "a simulated time ahead of the clock's", f": {sim}")
        return True

    def _for_own(
        self, ident: bytes, topic: bytes, frame: bytes, payload_at: int, subject: Subject
    ) -> bool:
        """Whether the message is for a subject its sender may send for (counted if not)."""
        try:
            data = msgpack.unpackb(frame[payload_at:], raw=False)
            named = data[subject.field]
        except Exception:  # msgpack raises several unrelated types; a short list, no name
            named = None
        if not isinstance(named, str):
            return self._refuse(ident, f"{topic.decode()!r} names no subject")
        key = ident, topic, named
        may = self._subject_rights.get(key)
        if may is None:
            may = subject.allows(self._names[ident].decode(), named)
            if len(self._subject_rights) < MAX_SUBJECT_RIGHTS:
                self._subject_rights[key] = may
        if not may:
            return self._refuse(ident, f"may not send {topic.decode()!r} for {named!r}")
        return True

    def _refuse(self, ident: bytes, why: str, detail: str = "") -> bool:
        name = self._names[ident].decode()
        self.refused[name] += 1
        # Logged the first few times for each sender and reason (a bounded table:
        # modules times restricted topics, and the clock).
        self._refusals_logged[name, why] += 1
        n = self._refusals_logged[name, why]
        if n <= _LOG_FIRST or n % 1000 == 0:
            log.warning("central: a message from %s refused (%s%s)", name, why, detail)
        return False

    def _on_pub(self, ident: bytes, frame: bytes) -> None:
        self._accepted[ident] += 1
        self._dirty.add(ident)
        start, end, topic = P.peer_span(frame)
        if self.permissions is not None and not self._may_send(ident, topic, frame, end):
            return
        receivers = self._subs.get(topic)
        if receivers and end > start + 1:  # directed: only the named module
            dest = self._ids.get(frame[start + 1 : end])
            receivers = [dest] if dest in receivers else []
        receivers = receivers or []
        if (
            topic == _TICK
            and self._wakes
            and end == start + 1
            and (self._clock_name is None or self._names[ident] == self._clock_name)
        ):  # the clock's tick (any, in a system with no clock named): for those woken too
            woken = [d for d in self._wakes.due(_tick_time(frame, end)) if d not in receivers]
            receivers = [*receivers, *woken] if woken else receivers
        self._forward(P.PUB, ident, frame, receivers, start, end)
        if self._recorder is not None and topic not in self._unrecorded_topics:
            self._record("pub", self._names[ident], topic, receivers, frame)

    def _on_query(self, ident: bytes, frame: bytes) -> None:
        start, end, topic = P.peer_span(frame)
        target = frame[start + 1 : end]
        self._accepted[ident] += 1
        self._dirty.add(ident)
        if self.permissions is not None and not self._may_send(ident, topic, frame, end):
            qid_b = P.query_id(frame).to_bytes(8, "little", signed=True)
            self._deliver(ident + P.ERROR + qid_b + b"query %s: not permitted" % topic)
            return
        dest, error = self._answerer(topic, target)
        if error:
            qid_b = P.query_id(frame).to_bytes(8, "little", signed=True)
            self._deliver(ident + P.ERROR + qid_b + error.encode())
            self._record("error", b"central", topic, [ident], frame)
            return
        assert dest is not None
        self._forward(P.QUERY, ident, frame, [dest], start, end)
        asked = self._asked
        if len(asked) >= MAX_OPEN_QUERIES:  # unanswered ones (timed out) are forgotten
            del asked[next(iter(asked))]
        asked[self._names[ident], P.query_id(frame)] = dest
        self._record("query", self._names[ident], topic, [dest], frame)

    def _answerer(self, topic: bytes, target: bytes) -> tuple[bytes | None, str]:
        """The module a query of ``topic`` goes to (``target``, or the first that
        subscribed), or why it cannot be asked."""
        handlers = self._subs.get(topic, [])
        what = f"query {topic.decode()!r}"
        if target:
            dest = self._ids.get(target)
            if dest is None:
                return None, f"{what}: module {target.decode()!r} is not connected"
            if dest not in handlers:
                return None, f"{what}: module {target.decode()!r} does not handle it"
            return dest, ""
        if handlers:
            return handlers[0], ""
        return None, f"{what}: no module handles it"

    def _on_resp(self, ident: bytes, frame: bytes) -> None:
        start, end, topic = P.peer_span(frame)
        self._accepted[ident] += 1
        self._dirty.add(ident)
        if self._clock_name is not None and not self._may_send(ident, b"", frame, end):
            return
        asker = frame[start + 1 : end]
        dest = self._ids.get(asker)
        # Only the module asked answers, once: any other reply is forged (counted, dropped).
        key = (asker, P.query_id(frame))
        if dest is None or self._asked.get(key) != ident:
            self.forged[self._names[ident].decode()] += 1
            self._record("resp", self._names[ident], topic, [], frame)
            raise ValueError("a reply to a query this module was not asked")
        del self._asked[key]
        self._forward(P.RESP, ident, frame, [dest], start, end)
        self._record("resp", self._names[ident], topic, [dest], frame)

    def _on_asked(self, ident: bytes, frame: bytes) -> None:
        if time.monotonic() - self._welcomed_at.get(ident, 0.0) > P.ASKED_WINDOW_S:
            raise ValueError("claims to be answering queries long after it joined")
        claims = msgpack.unpackb(frame[P.PREFIX :])
        if not isinstance(claims, list) or len(claims) > P.MAX_ANSWERING:
            raise ValueError(f"at most {P.MAX_ANSWERING} [asker, query id] pairs")
        for claim in claims:
            asker, qid = claim
            if not isinstance(asker, str) or isinstance(qid, bool) or not isinstance(qid, int):
                raise ValueError(f"a claim is [asker, query id], got {claim!r}")
            # Never over a query this central saw asked of another.
            self._asked.setdefault((asker.encode(), qid), ident)
        while len(self._asked) > MAX_OPEN_QUERIES:
            del self._asked[next(iter(self._asked))]

    # ------------------------------------------------------------ direct queries

    def _on_direct(self, ident: bytes, frame: bytes) -> None:
        endpoint = frame[P.PREFIX :]
        if endpoint:
            self._direct[ident] = check_endpoint(endpoint.decode()).encode()
        else:
            self._direct.pop(ident, None)

    def _on_route(self, ident: bytes, frame: bytes) -> None:
        """Where ``ident`` may ask a query directly: checked as a query would be."""
        topic, target = msgpack.unpackb(frame[P.PREFIX :])
        if not isinstance(topic, str) or not isinstance(target, str):
            raise ValueError(f"a route request is [topic, target], got {[topic, target]!r}")
        topic_b = topic.encode()
        name = endpoint = ""
        if self.permissions is not None and not self._permitted(ident, topic_b):
            error = f"query {topic!r}: not permitted"
        else:
            dest, error = self._answerer(topic_b, target.encode())
            if dest is not None:
                name = self._names[dest].decode()
                endpoint = self._direct.get(dest, b"").decode()
                if endpoint:  # told when it goes: its route is then forgotten
                    self._routed.setdefault(dest, set()).add(ident)
        recording = self._recorder is not None
        self._send(
            ident + P.ROUTE + msgpack.packb([topic, target, name, endpoint, recording, error])
        )

    def _on_copy(self, ident: bytes, frame: bytes) -> None:
        """A direct query of ``ident``'s and its reply, recorded as if routed here."""
        if self._recorder is None:
            return
        query, reply = msgpack.unpackb(frame[P.PREFIX :])
        if not isinstance(query, bytes) or not isinstance(reply, bytes):
            raise ValueError("a copy is [query frame, reply frame]")
        if query[P.IDENT_LEN : P.PREFIX] != P.QUERY or reply[P.IDENT_LEN : P.PREFIX] != P.RESP:
            raise ValueError("a copy is [query frame, reply frame]")
        _, _, _, topic, asker, _ = P.parse_data(query)
        _, _, _, reply_topic, responder, _ = P.parse_data(reply)
        dest = self._ids.get(responder)
        if asker != self._names[ident] or dest is None or dest not in self._direct:
            raise ValueError("a copy of a direct query that is not this module's own")
        self._record("query", asker, topic, [dest], query)
        self._record("resp", responder, reply_topic, [ident], reply)

    def _on_idle(self, ident: bytes, frame: bytes) -> None:
        sent, consumed = msgpack.unpackb(frame[P.PREFIX :])
        for v in (sent, consumed):
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2**63:
                raise ValueError(f"an idle report's counts must be integers >= 0, got {v!r}")
        self._reported[ident] = (sent, consumed)
        self._dirty.add(ident)

    def counts_table(self) -> dict[str, dict[str, int]]:
        """Per module: what it reported (sent, consumed) and what central counted."""
        table = {}
        for ident, name in self._names.items():
            sent, consumed = self._reported.get(ident, (0, 0))
            table[name.decode()] = {
                "sent": sent,
                "consumed": consumed,
                "accepted": self._accepted[ident],
                "delivered": self._delivered[ident],
            }
        return table

    def quiescent(self) -> bool:
        """Whether every module's last idle report balances what central counted for it:
        all it sent has arrived here, all delivered to it has been consumed."""
        dirty = self._dirty
        if dirty:
            reported, accepted, delivered = self._reported, self._accepted, self._delivered
            names, unbalanced = self._names, self._unbalanced
            for ident in dirty:
                sent, consumed = reported.get(ident, (0, 0))
                if ident in names and (sent != accepted[ident] or consumed != delivered[ident]):
                    unbalanced.add(ident)
                else:
                    unbalanced.discard(ident)
            dirty.clear()
        return not self._unbalanced

    def _want_reports(self) -> None:
        """Idle reports are wanted (a quiescence wait, a counts request): for the next
        ``REPORTS_HOLD_S`` seconds; turned on, every module reports afresh."""
        self._reports_until = time.monotonic() + P.REPORTS_HOLD_S
        if not self._reports:
            self._reports = True
            self._broadcast(P.REPORTS, b"\x01")

    def _on_quiet(self, ident: bytes, frame: bytes) -> None:
        self._want_reports()
        token = frame[P.PREFIX :]
        if len(token) > MAX_TOKEN:
            raise ValueError(f"a quiescence token of {len(token)} bytes (at most {MAX_TOKEN})")
        # One waiter per module: a newer request replaces its older one.
        waiters = [w for w in self._quiet_waiters if w[0] != ident]
        if len(waiters) >= MAX_WAITERS:
            raise ValueError(f"more than {MAX_WAITERS} modules waiting for quiescence")
        waiters.append((ident, token))
        self._quiet_waiters = waiters

    def _on_counts(self, ident: bytes, frame: bytes) -> None:
        self._want_reports()
        self._send(ident + P.COUNTS + msgpack.packb(self.counts_table()))

    def _on_who(self, ident: bytes, frame: bytes) -> None:
        topic = frame[P.PREFIX :]
        handlers = self._subs.get(topic)
        name = self._names.get(handlers[0], b"") if handlers else b""
        self._send(ident + P.WHO + msgpack.packb([topic.decode(), name.decode()]))

    def _record(
        self, kind: str, sender: bytes, topic: bytes, receivers: list[bytes], frame: bytes = b""
    ) -> None:
        if self._recorder is None:
            return
        names = [self._names.get(r, r).decode(errors="replace") for r in receivers]
        header, payload = b"", b""
        if frame:
            header = frame[P.PREFIX : P.PREFIX + P.HEADER.size]
            payload = P.parse_data(frame)[5]
        # Written when nothing waits to be routed (_write_records): recording a message
        # (decoding it, JSON, compression) costs 30 to 90 us, which sat in front of
        # every delivery of the pass and made realtime pose ages' tail 10 ms.
        self._unrecorded.append(
            (time.time(), kind, sender.decode(), topic.decode(), names, header, payload)
        )

    def _write_records(self, all_of_them: bool = False) -> None:
        """Write what was routed and not yet recorded, until something arrives to route
        (everything, with ``all_of_them``, or when too much is behind)."""
        records, write = self._unrecorded, self._recorder.write
        sock, events, pollin = self._sock, zmq.EVENTS, zmq.POLLIN
        all_of_them = all_of_them or len(records) >= _RECORD_BEHIND
        while records:
            at, *event = records.popleft()
            write(*event, at=at)
            if not all_of_them and sock.getsockopt(events) & pollin:
                break
