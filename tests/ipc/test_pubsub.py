"""Publish/subscribe semantics, in one process (no process boundary is under test here)."""

from __future__ import annotations

import time

import pytest

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Done, Hop, Ping, Point


@pytest.fixture
def pair(central_thread):
    _central, address = central_thread
    a = ipc.Module("a", address, strict=True)
    b = ipc.Module("b", address, strict=True)
    try:
        yield a, b
    finally:
        a.close()
        b.close()


def settle(*modules: ipc.Module, rounds: int = 5) -> None:
    for _ in range(rounds):
        for m in modules:
            m.listen(0.02)


def test_handler_gets_message_and_envelope(pair) -> None:
    a, b = pair
    got: list[tuple[int, ipc.Envelope]] = []
    b.subscribe(Ping, lambda m, e: got.append((m.n, e)))
    settle(a, b)
    for i in range(3):
        a.publish(Ping(i, "hi"))
    assert wait_until(lambda: len(got) == 3, step=lambda: b.listen(0.05))
    print([(n, e.sender, e.seq) for n, e in got])
    assert [n for n, _ in got] == [0, 1, 2]
    assert all(e.sender == "a" and e.name == "test.Ping" and not e.is_query for _, e in got)
    seqs = [e.seq for _, e in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == 3
    assert all(0 <= e.age < 5 and e.received_at >= e.sent_at - 0.01 for _, e in got)


def test_same_handler_replaces_other_handler_adds(pair) -> None:
    a, b = pair
    calls: list[str] = []

    def first(m, e):
        calls.append("first")

    def second(m, e):
        calls.append("second")

    b.subscribe(Ping, first)
    b.subscribe(Ping, first)  # again: replaces, not doubled
    b.subscribe(Ping, second)  # another: beside
    settle(a, b)
    a.publish(Ping(1))
    assert wait_until(lambda: len(calls) >= 2, step=lambda: b.listen(0.05))
    settle(b)
    assert calls == ["first", "second"]
    b.unsubscribe(Ping, first)
    a.publish(Ping(2))
    assert wait_until(lambda: len(calls) >= 3, step=lambda: b.listen(0.05))
    settle(b)
    assert calls == ["first", "second", "second"]


def test_unsubscribe_stops_delivery(pair) -> None:
    a, b = pair
    got: list[int] = []
    b.subscribe(Ping, lambda m, e: got.append(m.n))
    settle(a, b)
    a.publish(Ping(1))
    assert wait_until(lambda: got == [1], step=lambda: b.listen(0.05))
    b.unsubscribe(Ping)
    settle(a, b)
    a.publish(Ping(2))
    settle(a, b, rounds=10)
    assert got == [1]


def test_queue_length_one_keeps_only_the_newest(pair) -> None:
    a, b = pair
    got: list[float] = []
    b.subscribe(Point, lambda m, e: got.append(m.x), queue_length=1)
    settle(a, b)
    for i in range(50):
        a.publish(Point(i, 0))
    # Let everything arrive before dispatching: b does not listen meanwhile.
    time.sleep(0.2)
    b.listen(0)
    settle(b)
    print("handled", got, b.counts)
    assert got[-1] == 49.0
    assert len(got) < 50
    assert b.counts.handled + b.counts.dropped == 50


def test_queue_length_n_drops_the_oldest(pair) -> None:
    a, b = pair
    got: list[float] = []
    b.subscribe(Point, lambda m, e: got.append(m.x), queue_length=3)
    settle(a, b)
    for i in range(10):
        a.publish(Point(i, 0))
    time.sleep(0.2)
    b.listen(0)  # one drain takes all that arrived, then dispatches
    print(got)
    assert got == [7.0, 8.0, 9.0]
    assert b.counts.dropped == 7


def test_priority_higher_first_fifo_within(pair) -> None:
    a, b = pair
    order: list[str] = []
    b.subscribe(Hop, lambda m, e: order.append(f"hop{m.n}"), priority=1)
    b.subscribe(Done, lambda m, e: order.append(f"done{m.n}"), priority=5)
    b.subscribe(Ping, lambda m, e: order.append(f"ping{m.n}"), priority=1)
    settle(a, b)
    a.publish(Hop(1))
    a.publish(Ping(1))
    a.publish(Done(1))
    a.publish(Hop(2))
    a.publish(Done(2))
    a.publish(Ping(2))
    time.sleep(0.2)
    b.listen(0)
    print(order)
    assert order == ["done1", "done2", "hop1", "ping1", "hop2", "ping2"]


def test_handler_errors_are_counted_not_fatal(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        got: list[int] = []

        def bad(m, e):
            raise RuntimeError("boom")

        b.subscribe(Ping, bad)
        b.subscribe(Ping, lambda m, e: got.append(m.n))
        settle(a, b)
        a.publish(Ping(7))
        assert wait_until(lambda: got == [7], step=lambda: b.listen(0.05))
        assert b.counts.handler_errors == 1


def test_publish_checks_the_message(pair) -> None:
    a, _ = pair
    with pytest.raises(ipc.MessageError, match=r"test\.Ping\.n"):
        a.publish(Ping("one"))
    with pytest.raises(TypeError, match="not a message type"):
        a.publish(object())


def test_canonical_order_sorts_by_sender_then_sequence(central_thread) -> None:
    _, address = central_thread
    with (
        ipc.Module("z-sender", address) as z,
        ipc.Module("a-sender", address) as a,
        ipc.Module("rx", address, canonical_order=True) as rx,
    ):
        order: list[tuple[str, int]] = []
        rx.subscribe(Ping, lambda m, e: order.append((e.sender, m.n)))
        settle(z, a, rx)
        z.publish(Ping(1))
        z.publish(Ping(2))
        a.publish(Ping(3))
        time.sleep(0.2)
        rx.listen(0)
        assert order == [("a-sender", 3), ("z-sender", 1), ("z-sender", 2)]


def test_directed_publish_reaches_only_the_named_module(central_thread) -> None:
    _, address = central_thread
    with (
        ipc.Module("tx", address) as tx,
        ipc.Module("rx1", address) as rx1,
        ipc.Module("rx2", address) as rx2,
    ):
        got: dict[str, list[int]] = {"rx1": [], "rx2": []}
        rx1.subscribe(Ping, lambda m, e: got["rx1"].append(m.n))
        rx2.subscribe(Ping, lambda m, e: got["rx2"].append(m.n))
        settle(tx, rx1, rx2)
        tx.publish(Ping(1), to="rx2")
        tx.publish(Ping(2))
        tx.publish(Ping(3), to="nobody")
        assert wait_until(
            lambda: len(got["rx1"]) == 1 and len(got["rx2"]) == 2,
            step=lambda: (rx1.listen(0.02), rx2.listen(0.02)),
        )
        settle(rx1, rx2)
        assert got == {"rx1": [2], "rx2": [1, 2]}
