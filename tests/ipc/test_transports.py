"""The same bus over in-process, Unix-socket and TCP transports, chosen by address."""

from __future__ import annotations

import os
import uuid

import pytest
import zmq

import ipc
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong


def ping_pong(address: str, context: zmq.Context | None = None) -> list[int]:
    with (
        ipc.Module("a", address, context=context) as a,
        ipc.Module("b", address, context=context) as b,
    ):
        got: list[int] = []
        b.subscribe(Ping, lambda m, e: Pong(m.n + 1) if e.is_query else got.append(m.n))
        b.listen(0.05)
        a.publish(Ping(1))
        assert wait_until(lambda: got == [1], step=lambda: b.listen(0.02))
        reply: list[Pong] = []
        a.query_notify(Ping(10), lambda r, e: reply.append(r))
        assert wait_until(lambda: reply != [], step=lambda: (b.listen(0.01), a.listen(0.01)))
        return [*got, reply[0].n]


def test_inproc(sock_dir) -> None:
    ctx = zmq.Context()
    name = f"inproc://central-{uuid.uuid4().hex[:8]}"
    with ipc.Central(name, context=ctx):
        assert ping_pong(name, ctx) == [1, 11]
    ctx.term()


def test_unix_socket(sock_dir) -> None:
    address = f"ipc://{sock_dir}/c"
    with ipc.Central(address):
        assert ping_pong(address) == [1, 11]
    assert not os.path.exists(f"{sock_dir}/c")  # no socket file left behind


def test_unix_alias(sock_dir) -> None:
    with ipc.Central(f"unix://{sock_dir}/c") as c:
        assert c.address == f"ipc://{sock_dir}/c"
        assert ping_pong(f"unix://{sock_dir}/c") == [1, 11]


def test_tcp_with_a_free_port() -> None:
    with ipc.Central("tcp://127.0.0.1:0") as c:
        assert c.address.startswith("tcp://127.0.0.1:") and not c.address.endswith(":0")
        assert ping_pong(c.address) == [1, 11]


def test_address_from_the_environment(sock_dir, monkeypatch: pytest.MonkeyPatch) -> None:
    address = f"ipc://{sock_dir}/env"
    monkeypatch.setenv(ipc.ENV_VAR, address)
    assert ipc.central_address() == address
    with ipc.Central(), ipc.Module("envy") as m:
        assert m.address == address


def test_default_address_is_loopback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(ipc.ENV_VAR, raising=False)
    assert ipc.central_address() == "tcp://127.0.0.1:1381"


def test_one_central_at_two_addresses_routes_between_them(sock_dir, procs) -> None:
    """``Central(also_at=...)``: the one-process placement's central, over inproc for the
    modules of its own process and at ipc:// for a module in another process."""
    ctx = zmq.Context()
    outside = f"ipc://{sock_dir}/c"
    inside = f"inproc://central-{uuid.uuid4().hex[:8]}"
    with ipc.Central(outside, context=ctx, also_at=(inside,)) as central:
        assert central.also_at == (inside,)
        peer = procs.start("tests/ipc/peer.py", "echo", "server", env={ipc.ENV_VAR: outside})
        assert peer.stdout.readline().strip() == "ready"
        with ipc.Module("client", inside, context=ctx) as bus:
            pongs: list[Pong] = []
            bus.subscribe(Pong, lambda m, e: pongs.append(m))
            assert wait_until(lambda: bus.who_handles(ipc.spec_of(Pong).name) == "client")
            replies = [bus.query(Ping(n), to="server", timeout=5).n for n in range(3)]
            bus.publish(Ping(5))  # published back to us by the peer, across both addresses
            assert wait_until(lambda: pongs != [], step=lambda: bus.listen(0.02))
    ctx.term()
    print(replies, pongs)
    assert replies == [0, 2, 4]
    assert [(p.n, p.by) for p in pongs] == [(5, "server")]
    assert not os.path.exists(f"{sock_dir}/c")  # both closed, the socket file removed


def test_an_address_reachable_from_other_hosts_is_refused_among_the_others_too() -> None:
    with pytest.raises(ValueError, match="reachable from other hosts"):
        ipc.Central("inproc://fine", also_at=("tcp://0.0.0.0:0",))
