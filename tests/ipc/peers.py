"""A raw peer of central for the bus tests: a connection of our own that speaks the
protocol by hand (ipc/protocol.py)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import msgpack
import zmq

import ipc
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping


def say_hello(address: str, name: str, info: dict | None = None) -> tuple[zmq.Socket, bytes]:
    """A connection of our own to central that has said hello as ``name`` (``info``: the
    hello's options), its answer not yet read: the socket and its identity."""
    ident = P.new_identity()
    sock = zmq.Context.instance().socket(zmq.DEALER)
    sock.setsockopt(zmq.ROUTING_ID, ident)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(address)
    sock.send(P.HELLO + ident + msgpack.packb([name, info or {}]))
    return sock, ident


def raw_peer(address: str) -> tuple[zmq.Socket, bytes]:
    """A connection of our own to central, welcomed as module "raw": the socket and its
    identity."""
    raw, ident = say_hello(address, "raw")
    if not (raw.poll(2000) and raw.recv()[P.IDENT_LEN : P.PREFIX] == P.WELCOME):
        raw.close(0)
        raise AssertionError("central did not welcome the raw peer")
    return raw, ident


def ping_frame(ident: bytes, n: int, sender: bytes | None = None) -> bytes:
    """A publish of ``Ping(n)`` as a module's frame, by hand: from ``ident``, or claiming to
    be from ``sender`` (a forged frame, when that is not the connection's identity)."""
    spec = ipc.spec_of(Ping)
    header = P.pack_header(n, time.time(), 0)
    return P.data_frame(P.PUB, sender or ident, header, spec.topic_field, b"", spec.encode(Ping(n)))


@contextlib.contextmanager
def ping_sink(address: str, name: str) -> Iterator[tuple[ipc.Module, list[int]]]:
    """A module that keeps the number of every ``Ping`` it handles, once central has its
    subscription (frames sent on another connection could otherwise reach central first)."""
    with ipc.Module(name, address) as sink:
        got: list[int] = []
        sink.subscribe(Ping, lambda m, e: got.append(m.n))
        assert wait_until(lambda: sink.who_handles(ipc.spec_of(Ping).name) == name)
        yield sink, got
