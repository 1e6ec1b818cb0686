"""Counts for quiescence: every module reports sent and consumed when idle; central agrees."""

from __future__ import annotations

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Done, Hop
from tests.ipc.test_query import start_peer


def test_a_chain_across_processes_becomes_quiescent_only_when_done(central_proc, procs) -> None:
    # origin --Hop--> relay (held: not listening yet) --Done--> sink
    hold = procs.start(
        "tests/ipc/peer.py", "hold", "relay", env={"SYNDICATE_CENTRAL": central_proc}
    )
    assert hold.stdout.readline().strip() == "subscribed"
    start_peer(procs, central_proc, "sink", "sink")
    with ipc.Module("origin", central_proc) as bus:
        done: list[int] = []
        bus.subscribe(Done, lambda m, e: done.append(m.n))
        bus.listen(0.1)
        for i in range(20):
            bus.publish(Hop(i))

        def table() -> dict:
            bus.listen(0.05)
            return bus.system_counts()

        # The relay has the Hops delivered but has not handled them: not quiescent.
        assert wait_until(lambda: table()["relay"]["delivered"] == 20)
        t = table()
        print(t)
        assert not ipc.quiescent(t)
        assert t["origin"]["accepted"] == 20
    # (origin has left; its row is gone, the rest must still balance)
    with ipc.Module("observer", central_proc) as obs:
        hold.stdin.write("go\n")
        hold.stdin.flush()
        assert wait_until(lambda: ipc.quiescent(obs.system_counts()), step=lambda: obs.listen(0.05))
        t = obs.system_counts()
        print(t)
        assert t["relay"]["consumed"] == 20 and t["relay"]["sent"] == 20
        assert t["sink"]["consumed"] == 20


def test_local_counts_add_up(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        b.subscribe(Hop, lambda m, e: None, queue_length=2)
        b.listen(0.05)
        for i in range(10):
            a.publish(Hop(i))
        import time

        time.sleep(0.2)
        b.listen(0)
        c = b.counts
        print(c)
        assert c.received == 10 and c.handled == 2 and c.dropped == 8 and c.consumed == 10
        assert a.counts.sent == 10


def test_await_quiet_returns_once_a_chain_of_reactions_has_finished(central_proc, procs) -> None:
    # origin --Hop--> relay process --Done--> origin: the barrier waits for the whole chain.
    start_peer(procs, central_proc, "relay", "relay")
    with ipc.Module("origin", central_proc) as bus:
        done: list[int] = []
        bus.subscribe(Done, lambda m, e: done.append(m.n))
        bus.listen(0.1)
        for step in range(20):
            bus.publish(Hop(step))
            bus.await_quiet(timeout=5)
            # Quiescent means the relay's answer has been handled here already.
            assert done == list(range(step + 1))


def test_await_quiet_names_the_module_that_holds_it_up(central_proc, procs) -> None:
    hold = procs.start(
        "tests/ipc/peer.py", "hold", "stuck", env={"SYNDICATE_CENTRAL": central_proc}
    )
    assert hold.stdout.readline().strip() == "subscribed"
    with ipc.Module("origin", central_proc) as bus:
        bus.publish(Hop(1))
        import pytest

        with pytest.raises(ipc.IpcError, match=r"not quiescent after 0\.5 s; waiting for stuck"):
            bus.await_quiet(timeout=0.5)
