"""Hostile input: random frames at central and at a module are counted and logged, never fatal."""

from __future__ import annotations

import uuid

import msgpack
import pytest
import zmq
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ipc
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong
from tests.ipc.peers import ping_frame, ping_sink, raw_peer

_SETTINGS = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def raw_push(address: str, ident: bytes | None = None) -> zmq.Socket:
    """A raw connection to central; with ``ident``, that is its routing id (a module's
    identity is its connection's)."""
    s = zmq.Context.instance().socket(zmq.DEALER)
    s.setsockopt(zmq.LINGER, 2000)  # deliver what was sent before close
    if ident is not None:
        s.setsockopt(zmq.ROUTING_ID, ident)
    s.connect(address)
    return s


@_SETTINGS
@given(frames=st.lists(st.binary(max_size=80), min_size=1, max_size=20))
def test_random_frames_at_central(central_thread, frames: list[bytes]) -> None:
    central, address = central_thread
    before = sum(central.bad.values())
    push = raw_push(address)
    # Also well-formed kinds with garbage after them, from an unregistered and a registered id.
    ident = uuid.uuid4().bytes
    for f in frames:
        push.send(f)
        push.send(P.PUB + ident + f)
    push.close()
    # Central still routes: a query round trip through it succeeds.
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        b.subscribe(Ping, lambda m, e: Pong(m.n))
        reply: list[Pong] = []

        # Asked again while b's subscription is still on its way to central (a loaded
        # machine): "nobody handles it" is not what this test is about.
        def ask(*_: object) -> None:
            a.query_notify(Ping(3), lambda r, e: reply.append(r), on_error=ask)

        ask()
        assert wait_until(lambda: reply == [Pong(3)], step=lambda: (b.listen(0.01), a.listen(0.01)))
    # Each PUB from the unregistered id is bad; the raw frames nearly always are too.
    # (They come on another socket than the round trip's, so they may be counted after it.)
    assert wait_until(lambda: sum(central.bad.values()) - before >= len(frames))


@_SETTINGS
@given(payload=st.binary(max_size=60))
def test_random_payloads_through_central_at_a_module(central_thread, payload: bytes) -> None:
    _central, address = central_thread
    with ipc.Module("victim", address) as victim:
        got: list[Ping] = []
        victim.subscribe(Ping, lambda m, e: got.append(m))
        victim.listen(0.02)
        # A registered raw sender whose payloads are not what test.Ping declares.
        ident = P.new_identity()
        push = raw_push(address, ident)
        push.send(P.HELLO + ident + msgpack.packb(["vandal", {}]))
        topic = ipc.spec_of(Ping).topic_field
        push.send(P.data_frame(P.PUB, ident, P.pack_header(1, 0.0, 0), topic, b"", payload))
        good = ipc.spec_of(Ping).encode(Ping(1))
        push.send(P.data_frame(P.PUB, ident, P.pack_header(2, 0.0, 0), topic, b"", good))
        push.send(P.BYE + ident)
        push.close()
        assert wait_until(lambda: victim.counts.received == 2, step=lambda: victim.listen(0.02))
        victim.listen(0)
    c = victim.counts
    try:
        ipc.spec_of(Ping).decode(payload)
        valid = True
    except ipc.MessageError:
        valid = False
    assert c.bad == (0 if valid else 1)
    assert len(got) == (2 if valid else 1) and got[-1] == Ping(1)


@_SETTINGS
@given(frames=st.lists(st.binary(max_size=80), min_size=1, max_size=10))
def test_random_frames_straight_at_a_module(sock_dir, frames: list[bytes]) -> None:
    # A stand-in central that welcomes the module, then sends it garbage.
    ctx = zmq.Context.instance()
    router = ctx.socket(zmq.ROUTER)
    address = f"ipc://{sock_dir}/fake-{uuid.uuid4().hex[:6]}"
    router.bind(address)
    import threading

    def fake_central() -> None:
        rid, hello = router.recv_multipart()
        ident = hello[1 : P.PREFIX]
        router.send_multipart([rid, ident + P.WELCOME + msgpack.packb(["victim"])])
        while router.poll(50):  # HELLO retries, the heartbeat's beats
            router.recv_multipart()
        for f in frames:
            router.send_multipart([rid, ident + f])
        router.send_multipart([rid, ident + P.CONNECT + b"friend"])

    th = threading.Thread(target=fake_central)
    th.start()
    victim = ipc.Module("victim", address, presence=True)  # told of "friend" below
    th.join()
    assert wait_until(lambda: victim.is_connected("friend"), step=lambda: victim.listen(0.02))
    victim.close(wait=0)  # the stand-in is gone: no goodbye to wait for
    router.close(0)


def test_frames_that_crashed_central_are_counted_and_dropped(central_thread) -> None:
    central, address = central_thread
    before = sum(central.bad.values())
    # Through the normal API, an over-long name is refused at once, naming the limit.
    with pytest.raises(ValueError, match="longer than 255 bytes"):
        ipc.Module("x" * 256, address)
    # A raw HELLO with an over-long name, then its BYE (central used to register the name
    # before refusing it, then fail to forget it: KeyError, the bus down).
    ident = P.new_identity()
    push = raw_push(address, ident)
    push.send(P.HELLO + ident + msgpack.packb(["y" * 300, {}]))
    push.send(P.BYE + ident)
    push.close()
    # An idle report carrying inf, and one with a negative count (OverflowError before).
    other = P.new_identity()
    push = raw_push(address, other)
    push.send(P.HELLO + other + msgpack.packb(["reporter", {}]))
    push.send(P.IDLE + other + msgpack.packb([float("inf"), 0]))
    push.send(P.IDLE + other + msgpack.packb([-1, 2**64 - 1]))
    push.send(P.BYE + other)
    push.close()
    assert wait_until(lambda: sum(central.bad.values()) - before >= 3)
    # Central still routes, and forgot both raw peers.
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        b.subscribe(Ping, lambda m, e: Pong(m.n))
        # b's subscription and a's query come on two connections: wait for the first.
        assert wait_until(lambda: a.who_handles(ipc.spec_of(Ping).name) == "b")
        reply: list[Pong] = []
        a.query_notify(Ping(5), lambda r, e: reply.append(r))
        assert wait_until(lambda: reply == [Pong(5)], step=lambda: (b.listen(0.01), a.listen(0.01)))
        assert wait_until(lambda: central.modules == ["a", "b"])


def test_central_keeps_bounded_state_whatever_peers_send(central_thread) -> None:
    from ipc import broker

    central, address = central_thread
    forger = raw_push(address)
    # Random identities: counted together, not one entry (and log line) each.
    for _ in range(2000):
        forger.send(P.PUB + uuid.uuid4().bytes + b"junk")
    # The forger stays open until all 2,000 are counted: closed, what it still held after its
    # linger was dropped (in CI, 291 of them behind the hoarder's 300 MB after 20 s).
    # A registered raw peer: 300 quiescence requests with 1 MB tokens, and more
    # subscriptions than a module may hold.
    ident = P.new_identity()
    push = raw_push(address, ident)
    push.send(P.HELLO + ident + msgpack.packb(["hoarder", {}]))
    for _ in range(300):
        push.send(P.QUIET + ident + b"t" * 1_000_000)
    for i in range(broker.MAX_TOPICS_PER_MODULE + 50):
        push.send(P.SUB + ident + f"topic-{i}".encode())
    # 300 MB queued behind central's receive queue of 1,000 frames: both open until all is in.
    assert wait_until(lambda: central.bad[broker.UNREGISTERED] >= 2000, timeout=60), (
        f"counted {dict(central.bad)}, forged {dict(central.forged)}"
    )
    assert central.bad[broker.UNREGISTERED] == 2000
    forger.close()
    assert wait_until(lambda: central.bad["hoarder"] >= 300 + 50, timeout=60)
    push.close()
    assert set(central.bad) == {broker.UNREGISTERED, "hoarder"}
    assert central._quiet_waiters == []
    assert central._topics[ident] == broker.MAX_TOPICS_PER_MODULE


def test_a_message_of_several_parts_is_dropped_whole_and_what_follows_is_taken(
    central_thread,
) -> None:
    # Central reads what has arrived without asking the socket between frames (ipc/wire.py):
    # a message of two parts, sent with frames before and after it, must still be taken as
    # one message, never as a routing id and a frame that would speak for someone.
    from ipc import broker

    central, address = central_thread
    raw, ident = raw_peer(address)
    try:
        with ping_sink(address, "rx") as (rx, got):
            raw.send(ping_frame(ident, 1))
            raw.send_multipart([ping_frame(ident, 2), ping_frame(ident, 3)])
            raw.send(ping_frame(ident, 4))
            assert wait_until(lambda: got == [1, 4], step=lambda: rx.listen(0.01))
            rx.listen(0.2)
            assert got == [1, 4]
        assert central.forged[broker.UNREGISTERED] == 1
        assert central.bad[broker.UNREGISTERED] == 1
        assert central.bad["raw"] == 0
    finally:
        raw.close(0)


def test_a_message_over_the_size_limit_is_refused_at_the_sender(central_thread) -> None:
    _central, address = central_thread
    with ipc.Module("big", address) as big, ipc.Module("b", address) as b:
        got: list[Ping] = []
        b.subscribe(Ping, lambda m, e: got.append(m))
        # b's subscription and big's messages come on two connections: wait for the first.
        assert wait_until(lambda: big.who_handles(ipc.spec_of(Ping).name) == "b")
        big.max_message_bytes = 100  # a small bus: a Ping of 200 characters is over it
        with pytest.raises(ipc.MessageError, match="over the bus's limit of 100"):
            big.publish(Ping(1, "x" * 200))
        with pytest.raises(ipc.MessageError, match="over the bus's limit of 100"):
            big.query_notify(Ping(1, "x" * 200), lambda r, e: None)
        big.publish(Ping(2))  # a small one still goes
        assert wait_until(lambda: got == [Ping(2)], step=lambda: (b.listen(0.01), big.listen(0)))
        # What was refused was never counted as sent (quiescence would never come), and
        # the refused query is not left open.
        assert big.counts.sent == 1
        assert wait_until(lambda: big.system_counts()["big"]["accepted"] == 1)
        assert big._pending == {}
        # A reply refused for its size leaves the query open: a smaller one answers it.
        asked: list[ipc.Envelope] = []
        b.subscribe(Pong, lambda m, e: asked.append(e))
        assert wait_until(lambda: big.who_handles(ipc.spec_of(Pong).name) == "b")
        replies: list[Pong] = []
        big.query_notify(Pong(3), lambda r, e: replies.append(r))
        assert wait_until(lambda: len(asked) == 1, step=lambda: (big.listen(0), b.listen(0.01)))
        b.max_message_bytes = 100
        with pytest.raises(ipc.MessageError, match="over the bus's limit of 100"):
            b.respond(asked[0], Pong(3, "x" * 200))
        b.respond(asked[0], Pong(3, "ok"))
        assert wait_until(lambda: replies == [Pong(3, "ok")], step=lambda: big.listen(0.01))
        assert b.counts.sent == 1


def test_a_network_facing_central_must_be_asked_for_and_sockets_are_private(sock_dir) -> None:
    # Nothing authenticates peers yet: an address other hosts can reach is refused...
    with pytest.raises(ValueError, match="reachable from other hosts"):
        ipc.Central("tcp://0.0.0.0:0")
    # ...unless asked for; loopback and ipc:// need no asking.
    c = ipc.Central("tcp://0.0.0.0:0", insecure=True)
    c._close()
    ipc.Central("tcp://127.0.0.1:0")._close()
    # The launcher's ipc:// sockets are in a folder only this user can open.
    from syndicate.launcher import Stack

    stack = Stack({"robots": []})
    try:
        assert stack.dir.stat().st_mode & 0o777 == 0o700
    finally:
        stack.close()
