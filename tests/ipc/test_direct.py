"""Direct queries (ipc/direct.py): two hops instead of four, with central's rules kept."""

from __future__ import annotations

import signal
import threading
import time

import pytest

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Hop, Ping, Pong


def start_direct_peer(procs, address: str, *args: str, direct: str = "1"):
    """A peer (tests/ipc/peer.py) that offers direct queries; returns (process, endpoint)."""
    env = {"SYNDICATE_CENTRAL": address, "PEER_DIRECT": direct}
    p = procs.start("tests/ipc/peer.py", *args, env=env)
    first = p.stdout.readline()
    assert first.startswith("direct at "), (first, p.stderr.read() if p.poll() else "")
    assert p.stdout.readline().strip() == "ready"
    return p, first.split()[-1]


def test_a_direct_query_gets_the_same_reply_without_passing_central(
    central_thread, procs, sock_dir
) -> None:
    central, address = central_thread
    _, endpoint = start_direct_peer(procs, address, "echo", "server", direct=f"ipc://{sock_dir}/d")
    with ipc.Module("client", address) as bus:
        routed = [bus.query(Ping(n), timeout=5) for n in range(5)]
        through = central.counts_table()["client"]["accepted"]
        direct = [bus.query(Ping(n), timeout=5, direct=True) for n in range(50)]
        after = central.counts_table()
        bus.await_quiet(5.0)  # the barrier closes: no count is left unbalanced
        table = bus.system_counts()
    print("endpoint", endpoint, "routed", through, "after", after["client"], after["server"])
    assert endpoint == f"ipc://{sock_dir}/d"
    assert routed == [Pong(n * 2, by="server") for n in range(5)]
    assert direct == [Pong(n * 2, by="server") for n in range(50)]
    # Central saw the five routed queries and their replies, and none of the fifty.
    assert through == 5 and after["client"]["accepted"] == 5
    assert after["server"]["delivered"] == 5 and after["server"]["accepted"] == 5
    assert ipc.quiescent(table)


def test_a_module_that_offers_no_direct_socket_is_asked_through_central(
    central_thread, procs
) -> None:
    central, address = central_thread
    p = procs.start("tests/ipc/peer.py", "echo", "server", env={"SYNDICATE_CENTRAL": address})
    assert p.stdout.readline().strip() == "ready"
    with ipc.Module("client", address) as bus:
        replies = [bus.query(Ping(n), timeout=5, direct=True) for n in range(3)]
        table = central.counts_table()
    assert replies == [Pong(n * 2, by="server") for n in range(3)]
    # All three went through central: delivered to the server, its replies taken.
    assert table["server"]["delivered"] == 3 and table["client"]["accepted"] == 3


def test_a_responder_that_dies_fails_the_direct_query_waiting_on_it(central_thread, procs) -> None:
    """As central fails a routed query whose responder left: within its liveness, not at
    the asker's timeout."""
    _, address = central_thread
    peer, _ = start_direct_peer(procs, address, "slow", "slowpoke", "30")
    with ipc.Module("client", address) as bus:
        assert wait_until(lambda: bus.is_connected("slowpoke"), step=lambda: bus.listen(0.05))
        threading.Timer(0.5, peer.kill).start()
        t0 = time.monotonic()
        with pytest.raises(ipc.QueryError, match="'slowpoke' disconnected"):
            bus.query(Ping(1), to="slowpoke", timeout=20, direct=True)
        took = time.monotonic() - t0
    print("failed after", round(took, 2), "s")
    assert took < 5.0


def test_central_refuses_a_direct_route_its_permissions_refuse(sock_dir, procs) -> None:
    address = f"ipc://{sock_dir}/central"
    perms = ipc.Permissions(publish={"test.Ping": ("pilot*",)})
    with ipc.Central(address, permissions=perms):
        start_direct_peer(procs, address, "echo", "server")
        with ipc.Module("pilot-1", address) as pilot, ipc.Module("intruder", address) as bad:
            assert pilot.query(Ping(4), timeout=5, direct=True) == Pong(8, by="server")
            with pytest.raises(ipc.QueryError, match="not permitted"):
                bad.query(Ping(4), timeout=5, direct=True)


def test_a_recording_central_records_direct_queries_and_their_replies(sock_dir, procs) -> None:
    address = f"ipc://{sock_dir}/central"
    path = sock_dir / "run.ipclog"
    with ipc.Central(address, record=path):
        start_direct_peer(procs, address, "echo", "server")
        with ipc.Module("client", address) as bus:
            replies = [bus.query(Ping(n), timeout=5, direct=True) for n in range(3)]
            bus.listen(0.2)  # the copies leave after the replies
    assert replies == [Pong(n * 2, by="server") for n in range(3)]
    records = [r for r in ipc.read_recording(path) if r.kind in ("query", "resp")]
    print([(r.kind, r.sender, r.topic, r.receivers) for r in records])
    assert [(r.kind, r.sender, r.receivers) for r in records] == [
        ("query", "client", ["server"]),
        ("resp", "server", ["client"]),
    ] * 3
    assert [r.message() for r in records[::2]] == [Ping(n) for n in range(3)]
    assert [r.message() for r in records[1::2]] == [Pong(n * 2, by="server") for n in range(3)]


def test_a_stale_route_is_told_and_forgotten(central_thread, sock_dir) -> None:
    """A responder that stopped handling a message since the route was given: the direct
    query fails with its word, and the next one asks central again."""
    _, address = central_thread
    responder = ipc.Module("responder", address, context=None)
    responder.subscribe(Ping, lambda m, e: Pong(m.n, by="responder"))
    responder.subscribe(Hop, lambda m, e: responder.unsubscribe(Ping))
    assert responder.offer_direct(f"ipc://{sock_dir}/d") == f"ipc://{sock_dir}/d"
    done = threading.Event()
    thread = threading.Thread(target=lambda: responder.dispatch(until=done.is_set))
    thread.start()
    try:
        with ipc.Module("client", address) as bus:
            assert bus.query(Ping(1), timeout=5, direct=True) == Pong(1, by="responder")
            bus.publish(Hop(0))
            assert wait_until(lambda: bus.who_handles("test.Ping") is None)
            with pytest.raises(ipc.QueryError, match=r"'responder' does not handle 'test\.Ping'"):
                bus.query(Ping(2), timeout=5, direct=True)
            with pytest.raises(ipc.QueryError, match="no module handles it"):
                bus.query(Ping(3), timeout=5, direct=True)
    finally:
        done.set()
        thread.join(5)
        responder.close()
    assert not (sock_dir / "d").exists()  # its socket's file goes with it


def test_direct_queries_are_refused_on_a_simulated_clock_and_with_keys(
    central_thread, tmp_path
) -> None:
    _, address = central_thread
    with ipc.Module("sim", address, clock=ipc.SimClock()) as bus:
        with pytest.raises(ipc.IpcError, match="simulated clock"):
            bus.query(Ping(1), timeout=1, direct=True)
    with ipc.Module("m", address) as bus:
        with pytest.raises(ValueError, match="tcp://HOST:PORT or ipc://PATH"):
            bus.offer_direct("inproc://x")


def test_direct_queries_go_on_while_central_is_down_and_after_it_is_back(procs, sock_dir) -> None:
    """Once the route is known a direct query needs no central; the responder offers its
    socket again to the central that comes back, so a new asker finds it."""
    from tests.ipc.test_central_restart import _central

    address = f"ipc://{sock_dir}/central"
    central = _central(procs, address)
    start_direct_peer(procs, address, "echo", "server")
    with ipc.Module("client", address) as bus:
        assert bus.query(Ping(1), timeout=5, direct=True) == Pong(2, by="server")
        central.send_signal(signal.SIGKILL)
        central.wait()
        assert wait_until(lambda: bus.central_state == "lost", 10, lambda: bus.listen(0.02))
        during = [bus.query(Ping(n), timeout=5, direct=True) for n in range(3)]
        assert bus.central_state == "lost"
        _central(procs, address)
        assert wait_until(lambda: bus.central_state == "up", 20, lambda: bus.listen(0.02))
    with ipc.Module("newcomer", address) as late:
        assert wait_until(lambda: late.who_handles("test.Ping") == "server", 10)
        assert late.query(Ping(5), timeout=5, direct=True) == Pong(10, by="server")
        assert late.system_counts()["newcomer"]["accepted"] == 0  # asked directly
    assert during == [Pong(n * 2, by="server") for n in range(3)]


def test_junk_on_a_direct_socket_is_dropped_and_the_module_goes_on(central_thread) -> None:
    """Anyone who reaches the endpoint can send anything: short frames, frames of other
    kinds, several parts, a query of a type the module does not handle. None of it is
    answered as a query or stops the module; a real query after it is answered."""
    import zmq

    from ipc import protocol as P

    _, address = central_thread
    responder = ipc.Module("responder", address)
    endpoint = responder.offer_direct()  # before it subscribes: a direct queue is made then
    responder.subscribe(Ping, lambda m, e: Pong(m.n, by="responder"))
    done = threading.Event()
    thread = threading.Thread(target=lambda: responder.dispatch(until=done.is_set))
    thread.start()
    ctx = zmq.Context()
    junk = ctx.socket(zmq.DEALER)
    junk.connect(endpoint)
    try:
        header = P.pack_header(1, time.time(), 7)
        pong_query = P.direct_frame(P.QUERY, header, ipc.spec_of(Pong).topic_field, b"x", b"")
        for frame in (b"", b"\x00" * 5, P.NO_IDENTITY + P.PUB + header + b"\xff", pong_query):
            junk.send(frame)
        junk.send_multipart([b"a", b"b", b"c"])
        assert junk.poll(2000), "the query of a type it does not handle is refused"
        refusal = junk.recv()
        assert refusal[P.IDENT_LEN : P.PREFIX] == P.ERROR and b"does not handle" in refusal
        assert not junk.poll(300)  # nothing else is answered
        with ipc.Module("client", address) as bus:
            assert bus.query(Ping(3), timeout=5, direct=True) == Pong(3, by="responder")
    finally:
        junk.close(0)
        ctx.term()
        done.set()
        thread.join(5)
        responder.close()


def test_a_direct_query_asked_without_waiting_holds_the_barrier_until_its_reply(
    central_thread, procs
) -> None:
    """query_notify(direct=True): the reply comes to the handler, and while it is open the
    asker's idle report says a message is in flight, so quiescence waits for the reply
    (central never sees a direct query)."""
    _, address = central_thread
    start_direct_peer(procs, address, "slow", "slowpoke", "0.6")
    with ipc.Module("client", address) as bus:
        assert bus.query(Ping(0), timeout=5, direct=True) == Pong(0, by="slowpoke")  # routed
        got: list[tuple[int, str]] = []
        t0 = time.monotonic()
        pending = bus.query_notify(Ping(4), lambda r, e: got.append((r.n, e.sender)), direct=True)
        assert not pending.done and got == []
        bus.await_quiet(10.0)
        took = time.monotonic() - t0
        table = bus.system_counts()
    print("quiet after", round(took, 3), "s;", got, table["client"])
    assert got == [(4, "slowpoke")]  # handled before the barrier closed
    assert took >= 0.5
    assert table["client"]["sent"] == table["client"]["accepted"]  # balanced again


def test_a_direct_query_that_times_out_leaves_nothing_open(central_thread, procs) -> None:
    _, address = central_thread
    start_direct_peer(procs, address, "slow", "slowpoke", "1.0")
    with ipc.Module("client", address) as bus:
        errors: list[ipc.QueryError] = []
        bus.query_notify(
            Ping(1), lambda r, e: None, timeout=0.2, on_error=errors.append, direct=True
        )
        assert wait_until(lambda: errors != [], step=lambda: bus.listen(0.05))
        with pytest.raises(ipc.QueryTimeout, match="from module 'slowpoke'"):
            bus.query(Ping(2), timeout=0.2, direct=True)
        bus.await_quiet(5.0)  # nothing is left open: the barrier closes
        assert wait_until(lambda: ipc.quiescent(bus.system_counts()), step=lambda: bus.listen(0.05))
    assert isinstance(errors[0], ipc.QueryTimeout)
