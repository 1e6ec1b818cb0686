"""A subscriber that never reads does not stall the others: central keeps a bounded
backlog for it alone and drops its oldest, counted for it alone. (Before: one stalled
reader and a burst blocked all delivery for about 20 s and lost 48% of a legitimate
stream, and central blamed the legitimate reader.)"""

from __future__ import annotations

import threading
import time

import msgpack
import pytest
import zmq

import ipc
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping

BURST = 15_000


class StalledReader:
    """A registered subscriber to test.Ping that beats (so it stays connected) and never
    reads: its socket takes 10 frames, then central must keep or drop the rest."""

    def __init__(self, address: str) -> None:
        ctx = zmq.Context.instance()
        self.ident = P.new_identity()
        self.sock = ctx.socket(zmq.DEALER)
        self.sock.setsockopt(zmq.ROUTING_ID, self.ident)
        self.sock.setsockopt(zmq.RCVHWM, 10)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.connect(address)
        self.sock.send(P.HELLO + self.ident + msgpack.packb(["stalled", {}]))
        self.sock.send(P.SUB + self.ident + ipc.spec_of(Ping).topic)
        self._stop = threading.Event()
        self._beats = threading.Thread(target=self._beat, args=(address,), daemon=True)
        self._beats.start()

    def _beat(self, address: str) -> None:
        beat = zmq.Context.instance().socket(zmq.DEALER)
        beat.setsockopt(zmq.ROUTING_ID, P.beat_id(self.ident))
        beat.setsockopt(zmq.LINGER, 0)
        beat.connect(address)
        while not self._stop.wait(P.HEARTBEAT_PERIOD_S):
            beat.send(P.BEAT + self.ident, zmq.NOBLOCK)
        beat.close()

    def close(self) -> None:
        self._stop.set()
        self._beats.join()
        self.sock.close()


@pytest.mark.timeout(120)
def test_a_stalled_reader_loses_its_oldest_alone_and_the_others_get_everything(sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address, backlog=1000).start()
    stalled = StalledReader(address)
    try:
        with ipc.Module("pub", address) as pub, ipc.Module("reader", address) as reader:
            got: list[int] = []
            reader.subscribe(Ping, lambda m, e: got.append(m.n))
            reader.listen(0.05)
            assert wait_until(lambda: "stalled" in central.modules)
            t0 = time.monotonic()
            for i in range(BURST):
                pub.publish(Ping(i))
                if i % 500 == 0:
                    reader.listen(0)
            assert wait_until(
                lambda: len(got) == BURST, timeout=60, step=lambda: reader.listen(0.01)
            )
            elapsed = time.monotonic() - t0
            assert got == list(range(BURST))  # everything, in order
            # The stalled reader's socket and ZeroMQ's queue for it took at most 10,160
            # (in batches of at most 16: ipc.broker), central's backlog 1,000; the rest
            # were dropped, oldest first, counted for it and nobody else.
            dropped = central.dropped["stalled"]
            assert BURST - 1000 - 10_160 <= dropped < BURST - 1000
            assert set(central.dropped) == {"stalled"}
            assert len(central._backlog.queue(stalled.ident)) == 1000
            assert "stalled" in central.modules  # still connected: it only reads slowly
            print(f"{BURST} delivered in {elapsed:.2f} s; {dropped} dropped for the stalled one")
    finally:
        stalled.close()
        central.stop()


def test_backlogs_are_bounded_in_frames_and_bytes_each_and_in_all():
    from ipc.backlog import Backlogs

    b = Backlogs(frames=3, bytes_each=100, total_bytes=190)
    assert b.push(b"a", b"1" * 10, True) == []
    assert b.push(b"a", b"2" * 10, False) == []
    assert b.push(b"a", b"3" * 10, True) == []
    assert b.push(b"a", b"4" * 10, True) == [True]  # a's oldest, for a frame too many
    assert [f[:1] for f, _ in b.queue(b"a")] == [b"2", b"3", b"4"]
    assert b.push(b"a", b"5" * 90, False) == [False, True]  # room made in bytes
    assert b.push(b"b", b"6" * 101, True) == [True]  # over its own bound even alone
    assert b"b" not in b
    assert b.push(b"b", b"7" * 80, True) == []
    assert b.push(b"b", b"8" * 20, True) == [True]  # over the total: b's oldest goes
    assert b.size == 10 + 90 + 20 <= 190
    sent: list[tuple[bytes, bytes]] = []
    assert b.flush(lambda rid, frame: sent.append((rid, frame[:1]))) == {}
    assert sent == [(b"a", b"4"), (b"a", b"5"), (b"b", b"8")] and not b and b.size == 0


def _burst_and_close(address: str) -> None:
    pub = ipc.Module("pub", address)
    for i in range(BURST):
        pub.publish(Ping(i))
    pub.close()


@pytest.mark.timeout(120)
def test_a_module_that_closes_right_after_a_burst_loses_none_of_it(central_proc):
    # Central takes 1,000 frames of a connection at a time: the rest of a burst waits in
    # the sender's queue, and close must wait for it (it used to linger 0.5 s, then drop).
    import multiprocessing as mp

    address = central_proc
    with ipc.Module("reader", address) as reader:
        got: list[int] = []
        reader.subscribe(Ping, lambda m, e: got.append(m.n))
        reader.listen(0.05)
        pub = mp.get_context("fork").Process(target=_burst_and_close, args=(address,))
        pub.start()
        wait_until(lambda: len(got) == BURST, timeout=60, step=lambda: reader.listen(0.01))
        pub.join(timeout=30)
        assert pub.exitcode == 0
        assert got == list(range(BURST)), len(got)
