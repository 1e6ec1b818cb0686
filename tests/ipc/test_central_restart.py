"""Central killed and restarted on the same address: modules notice, hold, rejoin, resume."""

from __future__ import annotations

import signal
import time

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong
from tests.ipc.test_query import start_peer


def _central(procs, address: str):
    proc = procs.start("-m", "ipc.central", "--address", address)
    line = proc.stdout.readline()
    assert line.startswith("central: listening at"), (line, proc.stderr.read())
    return proc


def test_modules_rejoin_a_restarted_central_and_nothing_held_is_lost(procs, sock_dir) -> None:
    address = f"ipc://{sock_dir}/central"
    central = _central(procs, address)
    with ipc.Module("sender", address) as tx, ipc.Module("receiver", address) as rx:
        got: list[int] = []
        rx.subscribe(Ping, lambda m, e: got.append(m.n))
        tx.subscribe(Pong, lambda m, e: Pong(m.n + 1, "sender"))  # answers queries
        states: dict[str, list[str]] = {"sender": [], "receiver": []}
        tx.on_central(states["sender"].append)
        rx.on_central(states["receiver"].append)
        gone: list[str] = []
        rx.on_disconnect(gone.append)

        def both() -> None:
            tx.listen(0.01)
            rx.listen(0.01)

        assert wait_until(lambda: rx.is_connected("sender"), step=both)
        time.sleep(0.2)  # the subscription reaches central
        for n in range(3):
            tx.publish(Ping(n))
        assert wait_until(lambda: got == [0, 1, 2], step=both)

        central.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        assert wait_until(lambda: tx.central_state == rx.central_state == "lost", 10, both)
        noticed = time.monotonic() - killed
        for n in range(3, 8):  # while central is down: held, not lost
            tx.publish(Ping(n))
        tx.publish(ipc.ClockTick(1.0, 50))  # a type not held (hold=False): stale by then
        assert tx.held == 5 and tx.held_dropped == 0 and tx.stale_dropped == 1

        central.wait()
        _central(procs, address)
        back = time.monotonic()
        assert wait_until(lambda: tx.central_state == rx.central_state == "up", 20, both)
        rejoined = time.monotonic() - back
        assert wait_until(lambda: got == list(range(8)), 3, step=both), got
        tx.publish(Ping(8))
        assert wait_until(lambda: got[-1:] == [8], 3, step=both)
        # Handlers are renewed too: a query reaches the sender and its answer comes back.
        answers: list[int] = []
        rx.query_notify(Pong(41), lambda m, e: answers.append(m.n), to="sender", timeout=3)
        assert wait_until(lambda: answers == [42], 3, step=both)
        assert states == {"sender": ["lost", "up"], "receiver": ["lost", "up"]}
        both()
        assert rx.is_connected("sender") and gone == []
        # The new central's counts and the modules' agree: the lockstep barrier would hold.
        # (Asking for the counts turns idle reports on: both are pumped while they report.)
        assert wait_until(lambda: ipc.quiescent(rx.system_counts()), 5, step=both)
        table = rx.system_counts()
        assert table["sender"]["sent"] == table["sender"]["accepted"], table
    print(f"lost noticed in {noticed:.3f} s, rejoined {rejoined:.3f} s after the restart")
    assert noticed < 1.5  # CENTRAL_LOST_S (0.8 s) and a beat period of polling


def test_a_peer_that_died_while_central_was_down_is_reported_gone(procs, sock_dir) -> None:
    address = f"ipc://{sock_dir}/central"
    central = _central(procs, address)
    with ipc.Module("watcher", address) as bus:
        peer = start_peer(procs, address, "idle", "mortal")
        gone: list[str] = []
        bus.on_disconnect(gone.append)
        assert wait_until(lambda: bus.is_connected("mortal"), step=lambda: bus.listen(0.01))
        central.send_signal(signal.SIGKILL)
        central.wait()
        peer.send_signal(signal.SIGKILL)  # it dies too, with nobody to tell
        peer.wait()
        _central(procs, address)
        assert wait_until(lambda: gone == ["mortal"], 20, lambda: bus.listen(0.02)), gone
        assert bus.central_state == "up" and not bus.is_connected("mortal")


def test_a_module_central_gave_up_on_rejoins_and_its_counts_balance(central_thread) -> None:
    """Central sweeps a module it has not heard from in time (a loaded machine): the module
    hears of its own disconnection, says hello again, and its counts start afresh, as
    central's do, so quiescence still holds."""
    central, address = central_thread
    with ipc.Module("sender", address) as tx, ipc.Module("receiver", address) as rx:
        got: list[int] = []
        rx.subscribe(Ping, lambda m, e: got.append(m.n))
        states: list[str] = []
        tx.on_central(states.append)

        def both() -> None:
            tx.listen(0.01)
            rx.listen(0.01)

        assert wait_until(lambda: "sender" in central.modules, step=both)
        time.sleep(0.2)
        tx.publish(Ping(0))
        assert wait_until(lambda: got == [0], step=both)
        ident = central._ids[b"sender"]
        central._remove(ident, "a test's sweep")  # as the liveness sweep would
        tx.publish(Ping(1))  # sent before it hears: dropped at central, it no longer knows it
        assert wait_until(lambda: states == ["lost", "up"], 10, both), states
        tx.publish(Ping(2))
        assert wait_until(lambda: got[-1:] == [2], 5, both), got
        # (Asking for the counts turns idle reports on: both are pumped while they report.)
        assert wait_until(lambda: ipc.quiescent(rx.system_counts()), 5, step=both)
        table = rx.system_counts()
        assert table["sender"]["sent"] == table["sender"]["accepted"], table


def test_a_loss_and_return_unseen_between_two_looks_still_rejoins(procs, sock_dir) -> None:
    """On a loaded machine the module's own thread may not look while its heartbeat thread
    sees central lost and back: it must still rejoin (before, it stayed 'up' at a central
    that had none of its subscriptions)."""
    address = f"ipc://{sock_dir}/central"
    central = _central(procs, address)
    with ipc.Module("sleeper", address) as a, ipc.Module("sender", address) as b:
        got: list[int] = []
        a.subscribe(Ping, lambda m, e: got.append(m.n))
        assert wait_until(
            lambda: b.is_connected("sleeper"), step=lambda: (a.listen(0.01), b.listen(0.01))
        )
        central.send_signal(signal.SIGKILL)
        central.wait()
        assert wait_until(lambda: a._heartbeat.state == "lost", 5)  # a never looks
        _central(procs, address)
        assert wait_until(lambda: a._heartbeat.state == "back", 10)
        states: list[str] = []
        a.on_central(states.append)

        def both() -> None:
            a.listen(0.01)
            b.listen(0.01)

        assert wait_until(lambda: states == ["lost", "up"], 20, both), states
        assert wait_until(lambda: b.central_state == "up" and b.held == 0, 20, both)
        b.publish(Ping(1))
        assert wait_until(lambda: got == [1], 5, both), got
