"""Queries across real processes: blocking, non-blocking, delayed, to the asker only, failures."""

from __future__ import annotations

import time

import pytest

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong


def start_peer(procs, address: str, *args: str):
    p = procs.start("tests/ipc/peer.py", *args, env={"SYNDICATE_CENTRAL": address})
    line = p.stdout.readline()
    assert line.strip() == "ready", (line, p.stderr.read() if p.poll() is not None else "")
    return p


def test_blocking_query_gets_the_reply_from_another_process(central_proc, procs) -> None:
    start_peer(procs, central_proc, "echo", "server")
    with ipc.Module("client", central_proc) as bus:
        replies = [bus.query(Ping(n), timeout=5) for n in range(5)]
    print(replies)
    assert [r.n for r in replies] == [0, 2, 4, 6, 8]
    assert all(r.by == "server" for r in replies)


def test_other_handlers_run_while_a_query_waits(central_proc, procs) -> None:
    start_peer(procs, central_proc, "slow", "slowpoke", "0.5")
    start_peer(procs, central_proc, "echo", "echoer")
    with ipc.Module("client", central_proc) as bus:
        pongs: list[int] = []
        bus.subscribe(Pong, lambda m, e: pongs.append(m.n))
        bus.listen(0.1)
        bus.query_notify(Ping(41), lambda r, e: pongs.append(-1), to="echoer")
        ticks: list[float] = []
        bus.add_timer(0.05, lambda t, now: ticks.append(now))
        reply = bus.query(Ping(9), to="slowpoke", timeout=5)
    print("reply", reply, "ticks", len(ticks), "pongs", pongs)
    assert reply == Pong(9, by="slowpoke")
    assert -1 in pongs  # the notify reply was handled during the wait
    assert len(ticks) >= 3  # timers fired during the wait


def test_what_arrives_behind_a_reply_is_handled_after_the_query_returns(
    central_proc, procs
) -> None:
    """A blocking query returns as soon as its reply is taken, leaving what came behind it
    in the socket (module.py, _drain): none of it is lost or reordered."""
    start_peer(procs, central_proc, "chatty", "chatty", "200")
    with ipc.Module("client", central_proc) as bus:
        pongs: list[int] = []
        bus.subscribe(Pong, lambda m, e: pongs.append(m.n))
        assert wait_until(lambda: bus.who_handles(ipc.spec_of(Pong).name) == "client")
        reply = bus.query(Ping(7), to="chatty", timeout=5)
        during = len(pongs)
        assert wait_until(lambda: len(pongs) >= 200, step=lambda: bus.listen(0.05))
        bus.listen(0.2)
    print("during the query", during, "after", len(pongs))
    assert reply == Pong(7, by="chatty")
    assert during == 0  # sent after the reply: none handled before query() returned
    assert pongs == list(range(200))


def test_query_notify_returns_at_once_and_calls_back(central_proc, procs) -> None:
    start_peer(procs, central_proc, "echo", "server")
    with ipc.Module("client", central_proc) as bus:
        got: list[tuple[int, str]] = []
        pending = bus.query_notify(Ping(21), lambda r, e: got.append((r.n, e.sender)))
        assert not pending.done and got == []
        assert wait_until(lambda: got != [], step=lambda: bus.listen(0.05))
    assert got == [(42, "server")]


def test_delayed_response(central_proc, procs) -> None:
    start_peer(procs, central_proc, "late", "procrastinator")
    with ipc.Module("client", central_proc) as bus:
        t0 = time.monotonic()
        reply = bus.query(Ping(5), timeout=5)
        waited = time.monotonic() - t0
    assert reply == Pong(5, by="procrastinator")
    assert waited >= 0.25  # it was answered from a timer, after the handler returned


def test_response_goes_only_to_the_asker(central_proc, procs) -> None:
    start_peer(procs, central_proc, "echo", "server")
    with ipc.Module("asker", central_proc) as asker, ipc.Module("bystander", central_proc) as by:
        seen: list[str] = []
        by.subscribe(Pong, lambda m, e: seen.append("pong"))
        by.listen(0.1)
        reply = asker.query(Ping(1), timeout=5)
        for _ in range(10):
            by.listen(0.02)
    assert reply.n == 2
    assert seen == []
    assert by.counts.received == 0


def test_query_goes_to_one_handler_not_all(central_proc, procs) -> None:
    start_peer(procs, central_proc, "echo", "first")
    start_peer(procs, central_proc, "echo", "second")
    with ipc.Module("client", central_proc) as bus:
        by = {bus.query(Ping(1), timeout=5).by for _ in range(5)}
        assert by == {"first"}
        assert bus.query(Ping(1), to="second", timeout=5).by == "second"


def test_timeout_names_the_message_and_the_module(central_proc, procs) -> None:
    start_peer(procs, central_proc, "slow", "sleepy", "3")
    with ipc.Module("client", central_proc) as bus:
        with pytest.raises(
            ipc.QueryTimeout, match=r"'test\.Ping' from module 'sleepy' within 0\.3"
        ):
            bus.query(Ping(1), timeout=0.3)


def test_query_nobody_handles_fails_fast(central_proc) -> None:
    with ipc.Module("client", central_proc) as bus:
        with pytest.raises(ipc.QueryError, match=r"'test\.Ping': no module handles it"):
            bus.query(Ping(1), timeout=5)
        with pytest.raises(ipc.QueryError, match=r"module 'ghost' is not connected"):
            bus.query(Ping(1), to="ghost", timeout=5)
        errors: list[ipc.QueryError] = []
        bus.query_notify(Ping(1), lambda r, e: None, on_error=errors.append)
        assert wait_until(lambda: errors != [], step=lambda: bus.listen(0.05))
        assert "no module handles it" in str(errors[0])


def test_query_notify_timeout_calls_on_error(central_proc, procs) -> None:
    start_peer(procs, central_proc, "slow", "sleepy", "3")
    with ipc.Module("client", central_proc) as bus:
        errors: list[ipc.QueryError] = []
        bus.query_notify(Ping(1), lambda r, e: None, timeout=0.2, on_error=errors.append)
        assert wait_until(lambda: errors != [], step=lambda: bus.listen(0.05))
    assert isinstance(errors[0], ipc.QueryTimeout)


def test_respond_refuses_non_queries_and_double_answers(central_thread) -> None:
    _, address = central_thread
    with ipc.Module("a", address) as a, ipc.Module("b", address, strict=True) as b:
        envs: list[ipc.Envelope] = []
        b.subscribe(Ping, lambda m, e: envs.append(e))
        b.listen(0.05)
        a.publish(Ping(1))
        a.query_notify(Ping(2), lambda r, e: None)
        assert wait_until(lambda: len(envs) == 2, step=lambda: b.listen(0.05))
        pub_env, query_env = envs
        with pytest.raises(ipc.IpcError, match="not a query"):
            b.respond(pub_env, Pong(1))
        b.respond(query_env, Pong(2))
        with pytest.raises(ipc.IpcError, match="answered already"):
            b.respond(query_env, Pong(3))
