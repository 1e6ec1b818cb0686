"""What connections cost central: presence notices only to the modules that watch, no
state left by a refused or closed connection, and the memory of a burst of connections
given back once they close."""

from __future__ import annotations

import time
from pathlib import Path

import msgpack
import pytest
import zmq

import ipc
from ipc import protocol as P
from tests.conftest import Processes, wait_until
from tests.ipc.peers import say_hello

pytestmark = pytest.mark.timeout(120)


def _hello(address: str, name: str, presence: bool) -> tuple[zmq.Socket, list[str]]:
    """A raw connection welcomed as ``name``: the socket and the names its welcome gave."""
    sock, _ = say_hello(address, name, {"presence": presence})
    while sock.poll(2000):
        frame = sock.recv()
        if frame[P.IDENT_LEN : P.PREFIX] == P.WELCOME:
            return sock, msgpack.unpackb(frame[P.PREFIX :])
    raise AssertionError(f"central did not welcome {name}")


def _notices(sock: zmq.Socket) -> list[tuple[bytes, str]]:
    """The connect and disconnect notices waiting on ``sock``, in order."""
    got = []
    while sock.poll(200):
        frames = [sock.recv()]
        if frames[0][P.IDENT_LEN : P.PREFIX] == P.BATCH:
            frames = P.batched_frames(frames[0][P.PREFIX :])
        for f in frames:
            if f[P.IDENT_LEN : P.PREFIX] in (P.CONNECT, P.DISCONNECT):
                got.append((f[P.IDENT_LEN : P.PREFIX], f[P.PREFIX :].decode()))
    return got


def test_only_the_modules_that_watch_presence_are_told_who_comes_and_goes(central_thread):
    _, address = central_thread
    first = ipc.Module("first", address)
    quiet, quiet_names = _hello(address, "quiet", presence=False)
    watcher, watcher_names = _hello(address, "watcher", presence=True)
    assert quiet_names == [] and sorted(watcher_names) == ["first", "quiet", "watcher"]
    for i in range(20):
        ipc.Module(f"m{i}", address).close()
    first.close()
    told = _notices(watcher)
    assert [n for k, n in told if k == P.CONNECT] == [f"m{i}" for i in range(20)]
    assert [n for k, n in told if k == P.DISCONNECT] == [f"m{i}" for i in range(20)] + ["first"]
    assert _notices(quiet) == []
    quiet.close(0)
    watcher.close(0)


def test_a_module_that_asks_who_is_there_starts_watching(central_thread):
    _, address = central_thread
    with ipc.Module("asker", address) as asker:
        gone: list[str] = []
        other = ipc.Module("other", address)
        assert asker.is_connected("other")  # asks central at once: no notice was sent
        asker.on_disconnect(gone.append)
        late = ipc.Module("late", address)
        assert wait_until(lambda: asker.is_connected("late"), step=lambda: asker.listen(0.02))
        assert asker.peers == {"other", "late"}
        other.close()
        assert wait_until(lambda: gone == ["other"], step=lambda: asker.listen(0.02))
        assert not asker.is_connected("other")
        late.close()


def test_refused_hellos_leave_nothing_behind(central_thread):
    central, address = central_thread
    holder = ipc.Module("holder", address)
    for _ in range(200):
        sock, _ = say_hello(address, "holder")
        assert sock.poll(2000) and sock.recv()[P.IDENT_LEN : P.PREFIX] == P.REFUSE
        sock.close(0)
    # What central keeps per connection is kept only for the one it welcomed.
    welcomed = set(central._names)
    assert len(welcomed) == 1 and len(central._last_seen) == 1
    assert set(central._main_seen) | set(central._beat_rids) == welcomed
    holder.close()


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def test_central_gives_back_the_memory_of_connections_once_they_close(procs: Processes, sock_dir):
    address = f"ipc://{sock_dir}/central"
    central = procs.start("-m", "ipc.central", "--address", address)
    assert central.stdout.readline().startswith("central: listening")
    time.sleep(0.5)
    before = _rss_mb(central.pid)
    openers = [
        procs.start("-m", "tests.ipc.many_connections", address, "500", "--names", f"n{k}")
        for k in range(3)
    ]
    for o in openers:
        assert o.stdout.readline().startswith("open 500 welcomed 500")
    during = _rss_mb(central.pid)
    for o in openers:
        o.stdin.write("\n")
        o.stdin.flush()
    for o in openers:
        assert o.stdout.readline().strip() == "closed notices 0"  # none of them watched
    # Central forgets them (their connections closed) and gives the memory back.
    assert wait_until(lambda: _rss_mb(central.pid) < before + 8, timeout=20), (
        before,
        during,
        _rss_mb(central.pid),
    )
    assert during > before + 10  # 1,500 connections did take memory: the test can fail
