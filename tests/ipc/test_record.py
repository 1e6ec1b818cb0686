"""Central records every data message and presence event with timestamps."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

import ipc
from ipc.child import nice_of
from ipc.mcap import PRESENCE, read_mcap
from ipc.recorder import RECORDER_NICE, RecordingProcess
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Point, Pong


@pytest.mark.parametrize("apart", [False, True], ids=["in-process", "recording-process"])
def test_recording_holds_every_message_in_order(sock_dir, apart: bool) -> None:
    path = sock_dir / "run.ipclog"
    address = f"ipc://{sock_dir}/c"
    record = RecordingProcess(path, types=["tests.ipc.msgs"]) if apart else path
    central = ipc.Central(address, record=record).start()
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


def _children(pid: int) -> list[int]:
    kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(k) for k in kids]


@pytest.mark.timeout(60)
def test_a_central_killed_mid_run_leaves_its_recording_whole(procs, sock_dir) -> None:
    """Central's CLI records in a process of its own, niced; killed by SIGKILL, central
    cannot close the file, and its recording process does, with all that was routed."""
    address, path = f"ipc://{sock_dir}/c", sock_dir / "run.mcap"
    central = procs.start(
        "-m",
        "ipc.central",
        "--address",
        address,
        "--record",
        str(path),
        "--types",
        "tests.ipc.msgs",
    )
    assert central.stdout.readline().startswith("central: listening"), central.stderr.read()
    [recorder] = _children(central.pid)
    assert nice_of(recorder) == nice_of(central.pid) + RECORDER_NICE
    argv = Path(f"/proc/{recorder}/cmdline").read_bytes().split(b"\0")
    endpoint_dir = argv[argv.index(b"--dir") + 1].decode()  # its socket's, made by central
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        got: list[float] = []
        b.subscribe(Point, lambda m, e: got.append(m.x))
        assert wait_until(lambda: a.who_handles(ipc.spec_of(Point).name) == "b")
        for i in range(200):
            a.publish(Point(i, -i))
        assert wait_until(lambda: len(got) == 200, step=lambda: b.listen(0.02))
        # Central hands a message to its recording process after the deliveries of its
        # pass; killed before the handing, that message is lost (in-process recording, a
        # kill loses the chunk under way: up to a second of traffic).
        time.sleep(0.5)
        central.send_signal(signal.SIGKILL)
        central.wait(5)
        assert wait_until(lambda: not os.path.exists(f"/proc/{recorder}"), timeout=10)
    assert not os.path.exists(endpoint_dir)  # nothing left behind by the kill
    truncated: list[tuple[int, str]] = []
    records = list(read_mcap(path, on_truncated=lambda n, why: truncated.append((n, why))))
    assert truncated == []  # the file has its summary: closed, not cut short
    points = [r.data["x"] for r in records if r.topic == "test.Point"]
    assert points == [float(i) for i in range(200)]
    assert [r.data["module"] for r in records if r.topic == PRESENCE][:2] == ["a", "b"]


def test_a_recording_process_that_cannot_open_its_file_says_why(tmp_path) -> None:
    started = time.monotonic()
    with pytest.raises(ValueError, match="No such file or directory"):
        RecordingProcess(tmp_path / "no-such-dir" / "run.mcap")
    assert time.monotonic() - started < 20


@pytest.mark.timeout(60)
def test_a_recording_process_that_dies_costs_its_central_only_the_records(tmp_path) -> None:
    rec = RecordingProcess(tmp_path / "run.ipclog")
    pid = rec.pid
    assert pid is not None
    os.kill(pid, signal.SIGKILL)

    def write() -> bool:
        rec.write("pub", "a", "test.Point", ["b"])
        return rec.lost > 0

    assert wait_until(write)  # told once its pair is gone: counted lost, not waited on
    assert rec.pid is None
    started = time.monotonic()
    rec.close()
    assert time.monotonic() - started < 1.0


class _Listed:
    """A recorder of the user's own: the events in a list (the Recorder protocol)."""

    def __init__(self) -> None:
        self.events: list[tuple] = []
        self.closed = False
        self.lost, self.error = 0, ""

    def write(self, kind, sender, topic, receivers, header=b"", payload=b"", at=None) -> None:
        self.events.append((at, kind, sender, topic, receivers))

    def close(self) -> None:
        self.closed = True

    @property
    def written(self) -> int:
        return len(self.events)


def test_a_recorder_of_the_users_own_gets_each_event_with_its_time(sock_dir) -> None:
    address = f"ipc://{sock_dir}/c"
    mine = _Listed()
    assert isinstance(mine, ipc.Recorder)
    central = ipc.Central(address, record=mine).start()
    try:
        with ipc.Module("a", address) as a:
            for i in range(3):
                a.publish(Point(i, 0))
            a.listen(0.1)
    finally:
        central.stop()
    assert mine.closed
    points = [e for e in mine.events if e[3] == "test.Point"]
    assert [e[1:3] for e in points] == [("pub", "a")] * 3
    times = [e[0] for e in mine.events]
    assert all(isinstance(t, float) for t in times) and times == sorted(times)
    assert mine.events[0][1] == "connect"


def test_half_a_recorder_is_refused_naming_what_it_lacks(sock_dir) -> None:
    class WriteOnly:
        def write(self, *event) -> None:
            pass

    with pytest.raises(TypeError, match=r"WriteOnly is not an ipc\.record\.Recorder"):
        ipc.Central(f"ipc://{sock_dir}/c", record=WriteOnly())
