"""Central's batches and idle reports on demand (issue #16): fewer frames, nothing lost."""

from __future__ import annotations

import time

import msgpack

import ipc
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong
from tests.ipc.peers import ping_frame, ping_sink, raw_peer

BURST = 2000


def test_a_burst_to_one_receiver_arrives_in_fewer_frames_complete_and_in_order(sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()
    # A registered subscriber of our own that does not read until the burst is in: what
    # central had for it at each pass is waiting in its socket, as central sent it.
    raw, ident = raw_peer(address)
    try:
        raw.send(P.SUB + ident + ipc.spec_of(Ping).topic)
        with ipc.Module("pub", address) as pub:
            assert wait_until(lambda: "raw" in central.modules)
            time.sleep(0.1)  # the subscription is in
            for n in range(BURST):
                pub.publish(Ping(n))
            frames, got = 0, []
            deadline = time.monotonic() + 10
            while len(got) < BURST and time.monotonic() < deadline:
                if not raw.poll(100):
                    continue
                frames += 1
                for f in P.unbatch(raw.recv()):
                    if f[P.IDENT_LEN : P.PREFIX] == P.PUB:
                        payload = P.parse_data(f)[5]
                        got.append(ipc.spec_of(Ping).decode(payload).n)
        assert got == list(range(BURST))  # every message, in order
        # Central takes what has arrived before sending, 16 a batch at most.
        assert BURST / 16 <= frames < BURST * 3 / 4, frames
        print(f"{BURST} messages in {frames} frames")
    finally:
        raw.close(0)
        central.stop()


def test_idle_reports_are_sent_only_while_central_wants_them(sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()  # no clock: reports only on demand
    try:
        with ipc.Module("pub", address) as pub, ipc.Module("sub", address) as sub:
            got: list[int] = []
            sub.subscribe(Ping, lambda m, e: got.append(m.n))

            def both() -> None:
                pub.listen(0.01)
                sub.listen(0.01)

            assert wait_until(lambda: "sub" in central.modules, step=both)
            time.sleep(0.1)
            for n in range(10):
                pub.publish(Ping(n))
            assert wait_until(lambda: len(got) == 10, step=both)
            for _ in range(5):
                both()
            # Handled, and going idle, but nobody asked: no report reached central.
            row = central.counts_table()["sub"]
            assert row["delivered"] == 10 and row["consumed"] == 0, row
            # A counts request turns reports on: the modules report on their next idle
            # moment, and the system balances.
            assert wait_until(lambda: ipc.quiescent(sub.system_counts()), step=both)
            assert central.counts_table()["sub"]["consumed"] == 10
            # And off again, REPORTS_HOLD_S after the last request.
            assert wait_until(lambda: not central._reports, P.REPORTS_HOLD_S + 2, both)
            pub.publish(Ping(10))
            assert wait_until(lambda: len(got) == 11, step=both)
            for _ in range(5):
                both()
            assert central.counts_table()["sub"]["consumed"] == 10
    finally:
        central.stop()


def test_what_a_module_sends_while_it_handles_a_message_reaches_central_as_one_frame(sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()
    try:
        with (
            ipc.Module("asker", address) as asker,
            ipc.Module("echo", address) as echo,
            ipc.Module("sink", address) as sink,
        ):
            got: list[int] = []
            sink.subscribe(Pong, lambda m, e: got.append(m.n))
            # Five answers to each ping, sent from the handler: queued, sent together.
            echo.subscribe(Ping, lambda m, e: [echo.publish(Pong(m.n * 10 + k)) for k in range(5)])

            def all_three() -> None:
                for m in (asker, echo, sink):
                    m.listen(0.01)

            assert wait_until(lambda: len(central.modules) == 3, step=all_three)
            time.sleep(0.1)  # the subscriptions are in
            before = central.batches["echo"]
            asker.publish(Ping(1))
            asker.publish(Ping(2))
            assert wait_until(lambda: len(got) == 10, step=all_three)
            assert got == [10, 11, 12, 13, 14, 20, 21, 22, 23, 24]  # every one, in order
            batches = central.batches["echo"] - before
            assert 1 <= batches <= 2  # the two pings handled in one step, or one each
            assert central.batched["echo"] >= 10
            assert central.bad == {} and central.forged == {}
            # Outside the loop, batch() does the same: three messages, one frame.
            before = central.batches["asker"], central.batched["asker"]
            with asker.batch():
                for n in (7, 8, 9):
                    asker.publish(Ping(n))
                assert wait_until(lambda: True, step=all_three)  # not sent yet: queued
            assert wait_until(lambda: len(got) == 25, step=all_three)
            assert got[10:] == [70, 71, 72, 73, 74, 80, 81, 82, 83, 84, 90, 91, 92, 93, 94]
            assert central.batches["asker"] == before[0] + 1
            assert central.batched["asker"] == before[1] + 3
    finally:
        central.stop()


def test_a_module_waiting_sends_what_its_threads_other_modules_queued(sock_dir):
    """One thread, two modules: a handler of one publishes (queued), then waits on the
    other for that very message. The wait sends what the thread queued, or it would wait
    on itself."""
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()
    try:
        with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
            seen: list[int] = []
            b.subscribe(Pong, lambda m, e: seen.append(m.n))

            def relay(m: Ping, e: ipc.Envelope) -> None:
                a.publish(Pong(m.n))
                deadline = time.monotonic() + 2
                while not seen and time.monotonic() < deadline:
                    b.listen(0.05)

            a.subscribe(Ping, relay)
            assert wait_until(lambda: len(central.modules) == 2, step=lambda: b.listen(0.01))
            time.sleep(0.1)
            b.publish(Ping(5))
            t0 = time.monotonic()
            assert wait_until(lambda: seen == [5], step=lambda: a.listen(0.05))
            assert time.monotonic() - t0 < 1.5  # not after the relay's 2 s give-up
    finally:
        central.stop()


def test_a_batch_that_holds_what_no_batch_may_is_counted_and_the_rest_is_taken(sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()
    raw, ident = raw_peer(address)
    try:
        with ping_sink(address, "sink") as (sink, got):

            def ping(n: int) -> bytes:
                return ping_frame(ident, n)

            # A frame that claims another's identity.
            forged = ping_frame(ident, 9, sender=P.new_identity())
            nested = P.module_batch(ident, [ping(8)])
            hello = P.HELLO + ident + msgpack.packb(["again", {}])
            raw.send(P.module_batch(ident, [ping(1), nested, hello, forged, ping(2)]))
            raw.send(P.module_batch(ident, [ping(3)] * 17))  # over the bound: none taken
            raw.send(P.BATCH + ident + b"\xc1")  # does not decode
            assert wait_until(lambda: len(got) >= 2, step=lambda: sink.listen(0.01))
            for _ in range(20):
                sink.listen(0.01)
        assert got == [1, 2]
        assert central.bad["raw"] == 2 + 1 + 1 + 1  # nested, hello; forged; 17; undecodable
        assert central.forged["raw"] == 1
        assert central.batches["raw"] == 1 and central.batched["raw"] == 5
        assert "again" not in central.modules
    finally:
        raw.close(0)
        central.stop()
