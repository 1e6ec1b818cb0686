"""Central: the broker every module connects to.

Run it as its own process (``syndicate central`` or ``python -m ipc.central``)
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

import argparse
import logging
import signal
import struct
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import msgpack
import zmq

from ipc import protocol as P
from ipc.address import central_address
from ipc.record import Recorder

log = logging.getLogger("ipc.central")

_HWM = 100_000
_LOG_FIRST = 10  # malformed frames logged per sender before going quiet (still counted)


class Central:
    """The broker.

    Args:
        address: where to listen (see :func:`ipc.central_address`); a TCP port
            of 0 picks a free one (read :attr:`address` after).
        record: a file to record every data message and presence event to.
        context: the ZeroMQ context (default: the process-wide instance;
            ``inproc://`` modules must share it).
        liveness: seconds without a heartbeat before a module is declared gone.
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        record: str | Path | None = None,
        context: zmq.Context | None = None,
        liveness: float = P.LIVENESS_S,
    ) -> None:
        self._ctx = context or zmq.Context.instance()
        self._sock = self._ctx.socket(zmq.ROUTER)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.setsockopt(zmq.ROUTER_MANDATORY, 1)
        self._sock.setsockopt(zmq.SNDHWM, _HWM)
        self._sock.setsockopt(zmq.RCVHWM, _HWM)
        requested = central_address(address)
        self._sock.bind(requested)
        self.address: str = self._sock.getsockopt_string(zmq.LAST_ENDPOINT) or requested
        self.liveness = liveness
        self._recorder = Recorder(record) if record else None

        self._names: dict[bytes, bytes] = {}  # socket identity -> module name
        self._ids: dict[bytes, bytes] = {}  # module name -> socket identity
        self._subs: dict[bytes, list[bytes]] = {}  # topic -> identities, in subscription order
        self._last_seen: dict[bytes, float] = {}
        self._accepted: Counter[bytes] = Counter()
        self._delivered: Counter[bytes] = Counter()
        self._reported: dict[bytes, tuple[int, int]] = {}
        self.bad: Counter[str] = Counter()  # malformed frames by sender
        self.dropped: Counter[str] = Counter()  # messages central could not deliver, by receiver
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._handlers = {
            P.PUB: self._on_pub,
            P.QUERY: self._on_query,
            P.RESP: self._on_resp,
            P.SUB: self._on_sub,
            P.UNSUB: self._on_unsub,
            P.IDLE: self._on_idle,
            P.COUNTS: self._on_counts,
            P.WHO: self._on_who,
            P.BYE: self._on_bye,
        }

    # ----------------------------------------------------------- running

    def run(self) -> None:
        """Serve until :meth:`stop` is called (or the process is signalled)."""
        sock = self._sock
        next_sweep = time.monotonic() + P.SWEEP_PERIOD_S
        try:
            while not self._stop.is_set():
                if sock.poll(int(P.SWEEP_PERIOD_S * 1000)):
                    for _ in range(10_000):
                        try:
                            frames = sock.recv_multipart(zmq.NOBLOCK)
                        except zmq.Again:
                            break
                        self._on_frames(frames)
                now = time.monotonic()
                if now >= next_sweep:
                    self._sweep(now)
                    next_sweep = now + P.SWEEP_PERIOD_S
        finally:
            self._close()

    def start(self) -> Central:
        """Serve from a background thread (for the one-process placement and tests)."""
        self._thread = threading.Thread(target=self.run, name="ipc-central", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving; with :meth:`start`, waits for the thread to end."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def __enter__(self) -> Central:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close(self) -> None:
        self._sock.close(0)
        if self._recorder is not None:
            self._recorder.close()

    @property
    def modules(self) -> list[str]:
        """Names of the connected modules."""
        return sorted(n.decode() for n in self._ids)

    # ---------------------------------------------------------- frames

    def _on_frames(self, frames: list[bytes]) -> None:
        ident = frames[0]
        kind = frames[1] if len(frames) > 1 else b""
        try:
            if kind == P.BEAT:
                (main,) = frames[2:]
                if main in self._names:
                    self._last_seen[main] = time.monotonic()
                return
            if kind == P.HELLO:
                self._on_hello(ident, *frames[2:])
                return
            if ident not in self._names:
                raise ValueError("frames from a module that has not said hello")
            handler = self._handlers.get(kind)
            if handler is None:
                raise ValueError(f"unknown frame kind {kind[:8]!r}")
            self._last_seen[ident] = time.monotonic()
            handler(ident, frames[2:])
        except (ValueError, TypeError, struct.error, UnicodeDecodeError) as exc:
            self._count_bad(ident, exc)

    def _count_bad(self, ident: bytes, exc: Exception) -> None:
        sender = self._names.get(ident, b"").decode(errors="replace") or f"<{ident.hex()[:16]}>"
        self.bad[sender] += 1
        n = self.bad[sender]
        if n <= _LOG_FIRST or n % 1000 == 0:
            log.warning("central: malformed frames from %s dropped (%s; %d so far)", sender, exc, n)

    def _send(self, dest: bytes, frames: list[bytes]) -> bool:
        try:
            self._sock.send_multipart([dest, *frames], zmq.NOBLOCK)
            return True
        except zmq.Again:
            reason = "its queue is full"
        except zmq.ZMQError as exc:
            if exc.errno != zmq.EHOSTUNREACH:
                raise
            reason = "it is gone"
        name = self._names.get(dest, dest).decode(errors="replace")
        self.dropped[name] += 1
        if self.dropped[name] <= _LOG_FIRST or self.dropped[name] % 1000 == 0:
            log.warning("central: message to %s dropped (%s)", name, reason)
        return False

    def _deliver(self, dest: bytes, frames: list[bytes]) -> bool:
        if self._send(dest, frames):
            self._delivered[dest] += 1
            return True
        return False

    def _on_hello(self, ident: bytes, name: bytes, info: bytes) -> None:
        name.decode()
        if not name:
            raise ValueError("empty module name")
        msgpack.unpackb(info)
        holder = self._ids.get(name)
        if holder is not None and holder != ident:
            self._send(ident, [P.REFUSE, b"module name '%s' is already in use" % name])
            return
        if holder is None:
            for other in self._names:
                self._send(other, [P.CONNECT, name])
            self._names[ident], self._ids[name] = name, ident
            self._record("connect", name, b"", [])
            log.info("central: %s connected", name.decode())
        self._last_seen[ident] = time.monotonic()
        self._send(ident, [P.WELCOME, msgpack.packb([n.decode() for n in self._ids])])

    def _on_bye(self, ident: bytes, rest: list[bytes]) -> None:
        self._remove(ident, "left")

    def _remove(self, ident: bytes, why: str) -> None:
        name = self._names.pop(ident, None)
        if name is None:
            return
        del self._ids[name]
        self._last_seen.pop(ident, None)
        for idents in self._subs.values():
            if ident in idents:
                idents.remove(ident)
        for counter in (self._accepted, self._delivered):
            counter.pop(ident, None)
        self._reported.pop(ident, None)
        for other in self._names:
            self._send(other, [P.DISCONNECT, name])
        self._record("disconnect", name, b"", [])
        log.info("central: %s disconnected (%s)", name.decode(), why)

    def _sweep(self, now: float) -> None:
        for ident, seen in list(self._last_seen.items()):
            if now - seen > self.liveness:
                self._remove(ident, f"no heartbeat for {self.liveness} s")

    def _on_sub(self, ident: bytes, rest: list[bytes]) -> None:
        (topic,) = rest
        idents = self._subs.setdefault(topic, [])
        if ident not in idents:
            idents.append(ident)

    def _on_unsub(self, ident: bytes, rest: list[bytes]) -> None:
        (topic,) = rest
        idents = self._subs.get(topic, [])
        if ident in idents:
            idents.remove(ident)

    def _on_pub(self, ident: bytes, rest: list[bytes]) -> None:
        topic, header, payload = rest
        if len(header) != P.HEADER.size:
            raise ValueError("bad header")
        self._accepted[ident] += 1
        sender = self._names[ident]
        frames = [P.PUB, topic, sender, header, payload]
        receivers = [dest for dest in self._subs.get(topic, ()) if self._deliver(dest, frames)]
        self._record("pub", sender, topic, receivers, header, payload)

    def _on_query(self, ident: bytes, rest: list[bytes]) -> None:
        topic, target, header, payload = rest
        _, _, qid = P.unpack_header(header)
        self._accepted[ident] += 1
        asker = self._names[ident]
        handlers = self._subs.get(topic, [])
        if target:
            dest = self._ids.get(target)
            if dest is None:
                error = f"query {topic.decode()!r}: module {target.decode()!r} is not connected"
            elif dest not in handlers:
                error = f"query {topic.decode()!r}: module {target.decode()!r} does not handle it"
            else:
                error = ""
        else:
            dest = handlers[0] if handlers else None
            error = "" if dest else f"query {topic.decode()!r}: no module handles it"
        if error:
            self._deliver(ident, [P.ERROR, qid.to_bytes(8, "little", signed=True), error.encode()])
            self._record("error", asker, topic, [ident], header, error.encode())
            return
        assert dest is not None
        delivered = self._deliver(dest, [P.QUERY, topic, asker, header, payload])
        self._record("query", asker, topic, [dest] if delivered else [], header, payload)

    def _on_resp(self, ident: bytes, rest: list[bytes]) -> None:
        asker, header, topic, payload = rest
        if len(header) != P.HEADER.size:
            raise ValueError("bad header")
        self._accepted[ident] += 1
        responder = self._names[ident]
        dest = self._ids.get(asker)
        ok = dest is not None and self._deliver(dest, [P.RESP, responder, header, topic, payload])
        self._record("resp", responder, topic, [dest] if ok and dest else [], header, payload)

    def _on_idle(self, ident: bytes, rest: list[bytes]) -> None:
        (raw,) = rest
        sent, consumed = msgpack.unpackb(raw)
        self._reported[ident] = (int(sent), int(consumed))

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

    def _on_counts(self, ident: bytes, rest: list[bytes]) -> None:
        self._send(ident, [P.COUNTS, msgpack.packb(self.counts_table())])

    def _on_who(self, ident: bytes, rest: list[bytes]) -> None:
        (topic,) = rest
        handlers = self._subs.get(topic)
        name = self._names.get(handlers[0], b"") if handlers else b""
        self._send(ident, [P.WHO, topic, name])

    def _record(
        self,
        kind: str,
        sender: bytes,
        topic: bytes,
        receivers: list[bytes],
        header: bytes = b"",
        payload: bytes = b"",
    ) -> None:
        if self._recorder is None:
            return
        names = [self._names.get(r, r).decode(errors="replace") for r in receivers]
        self._recorder.write(kind, sender.decode(), topic.decode(), names, header, payload)


def main(argv: list[str] | None = None) -> int:
    """``python -m ipc.central``: run central in the foreground until signalled."""
    parser = argparse.ArgumentParser(prog="central", description="Run the bus broker.")
    parser.add_argument("--address", help="where to listen (default $SYNDICATE_CENTRAL or "
                        "tcp://127.0.0.1:1381)")
    parser.add_argument("--record", metavar="FILE", help="record all traffic to FILE")
    parser.add_argument("--verbose", action="store_true", help="log connects and disconnects")
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(asctime)s %(name)s %(message)s",
    )
    try:
        central = Central(args.address, record=args.record)
    except (ValueError, zmq.ZMQError) as exc:
        print(f"central: cannot listen at {args.address or central_address()}: {exc}",
              file=sys.stderr)
        return 2

    def _stop(signum: int, frame: object) -> None:
        central.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print(f"central: listening at {central.address}", flush=True)
    central.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
