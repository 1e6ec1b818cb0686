"""The event loop: listen, dispatch, timers, and other sockets or descriptors in the same loop."""

from __future__ import annotations

import os
import threading

import pytest
import zmq

import ipc
from tests.ipc.msgs import Ping


@pytest.fixture
def bus(central_thread):
    _, address = central_thread
    with ipc.Module("loop", address, strict=True) as m:
        yield m


def run_for(bus: ipc.Module, seconds: float) -> None:
    import time

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        bus.listen(end - time.monotonic())


def test_listen_with_nothing_to_do_returns_zero(bus) -> None:
    bus.listen(0.05)
    assert bus.listen(0.05) == 0


def test_periodic_one_shot_and_n_times_timers(bus) -> None:
    log: list[str] = []
    periodic = bus.add_timer(0.05, lambda t, now: log.append("p"))
    bus.call_later(0.08, lambda t, now: log.append("once"))
    three = bus.add_timer(0.03, lambda t, now: log.append("n"), count=3)
    run_for(bus, 0.5)
    periodic.cancel()
    n_before = log.count("p")
    run_for(bus, 0.15)
    print(log)
    assert log.count("once") == 1
    assert log.count("n") == 3 and three.fired == 3 and not three.active
    assert 5 <= n_before <= 11
    assert log.count("p") == n_before  # removed: it fires no more


def test_timers_fire_in_deadline_order(bus) -> None:
    order: list[int] = []
    bus.add_timer(0.09, lambda t, now: order.append(3), count=1)
    bus.add_timer(0.03, lambda t, now: order.append(1), count=1)
    bus.add_timer(0.06, lambda t, now: order.append(2), count=1)
    run_for(bus, 0.2)
    assert order == [1, 2, 3]


def test_remove_timer_by_reference(bus) -> None:
    hits: list[int] = []
    t = bus.add_timer(0.02, lambda t, now: hits.append(1))
    bus.remove_timer(t)
    run_for(bus, 0.1)
    assert hits == []


def test_bad_timer_arguments(bus) -> None:
    with pytest.raises(ValueError, match="interval must be >= 0"):
        bus.add_timer(-1, lambda t, now: None)
    with pytest.raises(ValueError, match="count must be >= 1"):
        bus.add_timer(1, lambda t, now: None, count=0)


def test_a_file_descriptor_in_the_same_loop(bus) -> None:
    r, w = os.pipe()
    got: list[bytes] = []
    bus.add_reader(r, lambda fd: got.append(os.read(fd, 100)))
    os.write(w, b"hello")
    run_for(bus, 0.1)
    bus.remove_reader(r)
    os.write(w, b"again")
    run_for(bus, 0.1)
    os.close(r)
    os.close(w)
    assert got == [b"hello"]


def test_another_zmq_socket_in_the_same_loop(bus) -> None:
    ctx = zmq.Context.instance()
    pull = ctx.socket(zmq.PULL)
    port = pull.bind_to_random_port("tcp://127.0.0.1")
    push = ctx.socket(zmq.PUSH)
    push.connect(f"tcp://127.0.0.1:{port}")
    got: list[bytes] = []
    bus.add_reader(pull, lambda s: got.append(s.recv()))
    push.send(b"x")
    push.send(b"y")
    run_for(bus, 0.2)
    push.close(0)
    pull.close(0)
    assert got == [b"x", b"y"]


def test_dispatch_until_stop(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        got: list[int] = []

        def on_ping(m: Ping, e: ipc.Envelope) -> None:
            got.append(m.n)
            if m.n == 3:
                b.stop()

        b.subscribe(Ping, on_ping)
        b.listen(0.05)
        th = threading.Thread(target=b.dispatch)
        th.start()
        for i in range(1, 4):
            a.publish(Ping(i))
        th.join(timeout=5)
        assert not th.is_alive()
        assert got == [1, 2, 3]


def test_a_timeout_already_past_does_not_wait_forever(bus) -> None:
    # A deadline computed a moment too late is negative; zmq would take it as "forever".
    import time

    t0 = time.monotonic()
    assert bus.listen(-0.5) == 0
    assert time.monotonic() - t0 < 5.0
