"""Presence: connect and disconnect events, is_connected, dead modules reported within a second."""

from __future__ import annotations

import signal
import time

import pytest

import ipc
from ipc import protocol as P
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


def test_a_frozen_module_is_reported_gone_after_the_liveness_period(central_proc, procs) -> None:
    """SIGSTOP: its libzmq answers no ping either, and central's closes the connection."""
    peer = start_peer(procs, central_proc, "idle", "frozen")
    with ipc.Module("watcher", central_proc) as bus:
        gone: list[float] = []
        bus.on_disconnect(lambda n: gone.append(time.monotonic()) if n == "frozen" else None)
        assert wait_until(lambda: bus.is_connected("frozen"), step=lambda: bus.listen(0.02))
        frozen_at = time.monotonic()
        peer.send_signal(signal.SIGSTOP)
        try:
            limit = P.LIVENESS_S + 1.0
            assert wait_until(lambda: gone != [], timeout=limit + 2, step=lambda: bus.listen(0.02))
        finally:
            peer.send_signal(signal.SIGCONT)
    print(f"reported {gone[0] - frozen_at:.3f} s after the freeze")
    assert P.LIVENESS_S - 0.5 < gone[0] - frozen_at < limit


BUSY = """
import select, sys, threading, time, logging
import ipc
logging.basicConfig(level=logging.WARNING, format="%(message)s")
stop = float("inf")  # set once the module is up: its start under the spinners may be slow
def spin():
    while time.monotonic() < stop:
        for _ in range(200_000):  # pure bytecode: holds the interpreter as long as it may
            pass
for _ in range(16):
    threading.Thread(target=spin, daemon=True).start()
bus = ipc.Module("busy", sys.argv[1])
losses = []
bus.on_central(lambda state: losses.append(state) if state == "lost" else None)
bus.on_central(lambda state: print("central", state, round(time.monotonic() - up, 2), flush=True))
up = time.monotonic()
stop = up + float(sys.argv[2])  # a net: the watcher says when its watch is over
print("up", flush=True)
while time.monotonic() < stop and not select.select([sys.stdin], [], [], 0)[0]:
    bus.listen(0.05)
stop = 0.0
print("losses", len(losses), flush=True)
bus.close()
"""


def busy_module_losses(procs, central: str, seconds: float) -> tuple[list[str], str, str]:
    """A module with 16 busy threads beside it, watched for ``seconds``: the losses the
    watcher saw of it, what it said of its own losses of central, and what the watcher's
    own bus went through (its losses of central, if any: what to look at when it fails)."""
    peer = procs.start("-c", BUSY, central, str(seconds + 60.0))  # it outlasts the watch
    assert peer.stdout.readline().strip() == "up", peer.stderr.read()
    states: list[str] = []
    with ipc.Module("watcher", central) as bus:
        lost: list[str] = []
        t0 = time.monotonic()
        bus.on_disconnect(
            lambda n: lost.append(n) or states.append(f"{n} gone at {time.monotonic() - t0:.2f} s")
        )
        bus.on_central(lambda s: states.append(f"central {s} at {time.monotonic() - t0:.2f} s"))
        assert wait_until(lambda: bus.is_connected("busy"), step=lambda: bus.listen(0.02))
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            bus.listen(0.05)
        if not bus.is_connected("busy") and "busy" not in lost:
            lost.append("busy")
    # Its time was its own: started, under its spinners, in up to 6 s on a loaded machine,
    # it left 29 s into a watch of 30 (its goodbye: "left"). It now leaves when told.
    peer.stdin.write("stop\n")
    peer.stdin.flush()
    out = []
    while line := peer.stdout.readline():  # when its own time is up
        out.append(line.strip())
    peer.wait(timeout=20)
    said = "; ".join(line for line in out if line.startswith("central"))
    losses = next((line for line in out if line.startswith("losses")), "")
    return lost, losses, f"watcher: {states}; busy module: {said}"


def central_why(proc) -> str:
    """The reasons central gave for each disconnection (it logs them with --verbose)."""
    proc.terminate()
    _, err = proc.communicate(timeout=10)
    return "; ".join(line for line in err.splitlines() if "disconnected" in line)


@pytest.mark.timeout(120)
def test_sixteen_busy_threads_beside_a_module_make_no_false_loss_in_30_s(procs, sock_dir):
    """Liveness is libzmq's: its I/O thread answers pings whatever the Python threads do,
    so neither central nor the module takes the other for lost."""
    address = f"ipc://{sock_dir}/central"
    central = procs.start("-m", "ipc.central", "--address", address, "--verbose")
    assert central.stdout.readline().startswith("central: listening at")
    lost, out, seen = busy_module_losses(procs, address, 30.0)
    why = central_why(central)
    print(f"watcher saw {lost}; the busy module said {out!r}; {seen}; central: {why}")
    assert lost == [], f"{seen}; central: {why}"
    assert out == "losses 0", f"{seen}; central: {why}"
