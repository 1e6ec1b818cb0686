"""Central records every data message and presence event with timestamps."""

from __future__ import annotations

import pytest

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Point, Pong


def test_recording_holds_every_message_in_order(sock_dir) -> None:
    path = sock_dir / "run.ipclog"
    address = f"ipc://{sock_dir}/c"
    central = ipc.Central(address, record=path).start()
    try:
        with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
            got: list[float] = []
            b.subscribe(Point, lambda m, e: got.append(m.x))
            b.subscribe(Ping, lambda m, e: Pong(m.n))
            b.listen(0.05)
            for i in range(10):
                a.publish(Point(i, -i))
            a.publish(Ping(5))  # nobody else subscribes: recorded with no receivers
            a.query_notify(Ping(7), lambda r, e: None)
            assert wait_until(lambda: len(got) == 10, step=lambda: (b.listen(0.02), a.listen(0.01)))
            for _ in range(5):
                b.listen(0.02)
                a.listen(0.02)
        assert wait_until(lambda: central.modules == [])  # both goodbyes are in
    finally:
        central.stop()
    records = list(ipc.read_recording(path))
    kinds = [r.kind for r in records]
    print(kinds)
    points = [r for r in records if r.topic == "test.Point"]
    assert [r.message().x for r in points] == [float(i) for i in range(10)]
    assert all(r.sender == "a" and r.receivers == ["b"] for r in points)
    assert [r.seq for r in points] == sorted(r.seq for r in points)
    assert kinds.count("query") == 1 and kinds.count("resp") == 1
    resp = next(r for r in records if r.kind == "resp")
    assert resp.message() == Pong(7) and resp.receivers == ["a"]
    assert kinds.count("connect") == 2 and kinds.count("disconnect") == 2
    times = [r.time for r in records]
    assert times == sorted(times)


def test_reading_a_file_that_is_not_a_recording(tmp_path) -> None:
    p = tmp_path / "x.ipclog"
    p.write_bytes(b"hello")
    with pytest.raises(ValueError, match=r"x\.ipclog: not a bus recording"):
        list(ipc.read_recording(p))
