"""Presence: connect and disconnect events, is_connected, dead modules reported within a second."""

from __future__ import annotations

import signal
import time

import pytest

import ipc
from tests.conftest import wait_until
from tests.ipc.test_query import start_peer


def test_connect_and_disconnect_events(central_proc, procs) -> None:
    with ipc.Module("watcher", central_proc) as bus:
        events: list[tuple[str, str]] = []
        bus.on_connect(lambda n: events.append(("connect", n)))
        bus.on_disconnect(lambda n: events.append(("disconnect", n)))
        peer = start_peer(procs, central_proc, "idle", "visitor")
        assert wait_until(lambda: ("connect", "visitor") in events, step=lambda: bus.listen(0.05))
        assert bus.is_connected("visitor") and "visitor" in bus.peers
        peer.terminate()  # clean exit: the module says goodbye
        assert wait_until(
            lambda: ("disconnect", "visitor") in events, step=lambda: bus.listen(0.05)
        )
        assert not bus.is_connected("visitor")


def test_a_killed_module_is_reported_within_one_second(central_proc, procs) -> None:
    peer = start_peer(procs, central_proc, "idle", "doomed")
    with ipc.Module("watcher", central_proc) as bus:
        gone: list[float] = []
        bus.on_disconnect(lambda n: gone.append(time.monotonic()) if n == "doomed" else None)
        assert bus.is_connected("doomed")
        killed_at = time.monotonic()
        peer.send_signal(signal.SIGKILL)  # no goodbye: only the heartbeat can tell
        assert wait_until(lambda: gone != [], timeout=3, step=lambda: bus.listen(0.02))
    print(f"reported {gone[0] - killed_at:.3f} s after the kill")
    assert gone[0] - killed_at < 1.0


def test_a_busy_module_stays_connected(central_proc, procs) -> None:
    # 'slow' blocks in a handler for 1.5 s: its heartbeat thread keeps it present.
    start_peer(procs, central_proc, "slow", "busy", "1.5")
    with ipc.Module("watcher", central_proc) as bus:
        from tests.ipc.msgs import Ping

        bus.query_notify(Ping(1), lambda r, e: None)
        lost: list[str] = []
        bus.on_disconnect(lost.append)
        t_end = time.monotonic() + 1.4
        while time.monotonic() < t_end:
            bus.listen(0.05)
        assert lost == [] and bus.is_connected("busy")


def test_a_name_in_use_is_refused(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("unique", address):
        with pytest.raises(ipc.ConnectError, match="'unique' is already in use"):
            ipc.Module("unique", address)


def test_no_central_gives_a_clear_error(sock_dir) -> None:
    with pytest.raises(ipc.ConnectError, match=r"did not answer within 0\.3 s"):
        ipc.Module("lonely", f"ipc://{sock_dir}/nobody", connect_timeout=0.3)


def test_bad_address_is_refused() -> None:
    with pytest.raises(ValueError, match="expected tcp://HOST:PORT"):
        ipc.Module("x", "http://localhost:1381")


def test_a_central_started_twice_says_so(sock_dir) -> None:
    with ipc.Central(f"ipc://{sock_dir}/central") as central:
        with pytest.raises(RuntimeError, match="serving already"):
            central.start()
