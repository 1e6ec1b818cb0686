"""Protocol *sequences* at central, from many raw peers in any order, with valid and invalid
fields (hypothesis stateful testing): central never dies, a legitimate stream beside them
is delivered whole and in order, and what central keeps stays bounded."""

from __future__ import annotations

import time
import uuid
from pathlib import Path

import msgpack
import zmq
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import Bundle, RuleBasedStateMachine, invariant, rule

import ipc
from ipc import broker
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping

PING = ipc.spec_of(Ping)
names = st.one_of(
    st.sampled_from(["alpha", "beta", "legit-rx", "legit-tx", "x" * 300, ""]),
    st.text(max_size=20),
)
topics = st.one_of(st.sampled_from([PING.topic, b"test.Pong", b"", b"t" * 300]), st.binary())
counts = st.one_of(st.integers(-5, 2**64 - 1), st.floats(allow_nan=True), st.text(max_size=3))


class CentralUnderFuzz(RuleBasedStateMachine):
    peers = Bundle("peers")

    def __init__(self) -> None:
        super().__init__()
        self.dir = Path("/tmp") / f"syn-{uuid.uuid4().hex[:10]}"
        self.dir.mkdir()
        self.address = f"ipc://{self.dir}/central"
        self.central = ipc.Central(self.address).start()
        self.tx = ipc.Module("legit-tx", self.address)
        self.rx = ipc.Module("legit-rx", self.address)
        self.got: list[int] = []
        self.rx.subscribe(
            Ping, lambda m, e: self.got.append(m.n) if e.sender == "legit-tx" else None
        )
        assert wait_until(lambda: self.rx.is_connected("legit-tx"), step=self.pump)
        time.sleep(0.05)  # the subscription reaches central
        self.sent = 0
        self.sockets: list[zmq.Socket] = []
        self.hellos = 0

    def pump(self) -> None:
        self.rx.listen(0.002)
        self.tx.listen(0)

    def _socket(self, ident: bytes | None) -> zmq.Socket:
        s = zmq.Context.instance().socket(zmq.DEALER)
        s.setsockopt(zmq.LINGER, 0)
        s.setsockopt(zmq.RCVHWM, 5)  # a peer that never reads, too
        if ident is not None:
            s.setsockopt(zmq.ROUTING_ID, ident)
        s.connect(self.address)
        self.sockets.append(s)
        return s

    @rule(target=peers, own=st.booleans())
    def connect(self, own: bool):
        ident = P.new_identity()
        return (self._socket(ident if own else None), ident)

    @rule(
        peer=peers,
        name=names,
        info=st.one_of(
            st.dictionaries(st.text(max_size=5), st.integers(-(2**63), 2**63 - 1)),
            st.integers(-(2**63), 2**63 - 1),
        ),
    )
    def hello(self, peer, name, info):
        sock, ident = peer
        self.hellos += 1
        sock.send(P.HELLO + ident + msgpack.packb([name, info]))

    @rule(peer=peers, topic=topics, sub=st.booleans())
    def subscribe(self, peer, topic, sub):
        sock, ident = peer
        sock.send((P.SUB if sub else P.UNSUB) + ident + topic)

    @rule(
        peer=peers,
        kind=st.sampled_from([P.PUB, P.QUERY, P.RESP]),
        to=names,
        qid=st.integers(-(2**63), 2**63 - 1),
        sim=st.floats(allow_nan=True),
        payload=st.one_of(st.just(PING.encode(Ping(-1))), st.binary(max_size=40)),
        topic=topics,
    )
    def data(self, peer, kind, to, qid, sim, payload, topic):
        sock, ident = peer
        header = P.pack_header(1, time.time(), qid, sim)
        field = bytes((len(topic) % 256,)) + topic[:255]
        peer_name = to.encode()[:255]
        sock.send(kind + ident + header + field + bytes((len(peer_name),)) + peer_name + payload)

    @rule(peer=peers, sent=counts, consumed=counts)
    def idle(self, peer, sent, consumed):
        sock, ident = peer
        sock.send(P.IDLE + ident + msgpack.packb([sent, consumed]))

    @rule(
        peer=peers,
        kind=st.sampled_from([P.QUIET, P.COUNTS, P.WHO, P.BYE, P.BEAT, P.ASKED]),
        body=st.binary(max_size=100),
    )
    def control(self, peer, kind, body):
        sock, ident = peer
        sock.send(kind + ident + body)

    @rule(peer=peers, claims=st.lists(st.tuples(names, st.integers(0, 5)), max_size=5))
    def asked(self, peer, claims):
        sock, ident = peer
        sock.send(P.ASKED + ident + msgpack.packb([list(c) for c in claims]))

    @rule(peer=peers, parts=st.lists(st.binary(max_size=30), min_size=1, max_size=4))
    def raw(self, peer, parts):
        sock, _ = peer
        sock.send_multipart(parts)

    @rule(peer=peers)
    def spoof(self, peer):
        """A frame claiming the legitimate sender's identity, from another connection."""
        sock, _ = peer
        header = P.pack_header(1, time.time(), 0)
        sock.send(
            P.data_frame(
                P.PUB, self.tx._identity, header, PING.topic_field, b"", PING.encode(Ping(-2))
            )
        )
        sock.send(P.BYE + self.tx._identity)

    @rule()
    def legit(self):
        self.tx.publish(Ping(self.sent))
        self.sent += 1
        self.pump()

    @invariant()
    def central_lives_and_keeps_little(self):
        c = self.central
        assert c._thread is not None and c._thread.is_alive()
        assert set(c.modules) >= {"legit-rx", "legit-tx"}
        assert len(c.modules) <= 2 + self.hellos
        assert len(c.bad) <= len(c.modules) + 1 + self.hellos  # names, plus <unregistered>
        assert len(c._quiet_waiters) <= len(c.modules)
        assert len(c._asked) <= broker.MAX_OPEN_QUERIES
        assert c._backlog.size <= c._backlog.total_bytes

    def teardown(self) -> None:
        try:
            for _ in range(3):
                self.legit()
            assert wait_until(lambda: len(self.got) == self.sent, 10, self.pump), (
                self.got,
                self.sent,
            )
            assert self.got == list(range(self.sent))  # whole, in order, nothing forged
            assert self.central._thread.is_alive()
        finally:
            for s in self.sockets:
                s.close(0)
            self.tx.close()
            self.rx.close()
            self.central.stop()
            for f in self.dir.iterdir():
                f.unlink()
            self.dir.rmdir()


CentralUnderFuzz.TestCase.settings = settings(
    max_examples=40,
    stateful_step_count=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
test_central_under_protocol_sequences = CentralUnderFuzz.TestCase
