"""Central's batches and idle reports on demand (issue #16): fewer frames, nothing lost."""

from __future__ import annotations

import time

import msgpack
import zmq

import ipc
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping

BURST = 2000


def test_a_burst_to_one_receiver_arrives_in_fewer_frames_complete_and_in_order(sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()
    ctx = zmq.Context.instance()
    # A registered subscriber of our own that does not read until the burst is in: what
    # central had for it at each pass is waiting in its socket, as central sent it.
    ident = P.new_identity()
    raw = ctx.socket(zmq.DEALER)
    raw.setsockopt(zmq.ROUTING_ID, ident)
    raw.setsockopt(zmq.LINGER, 0)
    raw.connect(address)
    try:
        raw.send(P.HELLO + ident + msgpack.packb(["raw", {}]))
        assert raw.poll(2000) and raw.recv()[P.IDENT_LEN : P.PREFIX] == P.WELCOME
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
