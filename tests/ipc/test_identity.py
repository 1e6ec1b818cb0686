"""Nobody speaks for another module: identity bound to the connection, replies only from
the module asked, rights to send per topic, the clock kept by its source alone.

Each test first does what an attacker did against the bus before (forge a frame, a
reply, a goodbye, a clock), then checks that it is refused and counted, and that the
legitimate traffic beside it still flows."""

from __future__ import annotations

import copy
import time
from collections.abc import Iterator

import msgpack
import pytest
import zmq

import ipc
from ipc import protocol as P
from ipc.broker import UNREGISTERED
from tests.conftest import wait_until
from tests.ipc.msgs import Ping, Pong
from tests.ipc.test_bad_input import raw_push

PING = ipc.spec_of(Ping)


def pump(*modules: ipc.Module) -> None:
    for m in modules:
        m.listen(0.005)


def forged_pub(ident: bytes, seq: int, n: int, sim: float = -1.0) -> bytes:
    header = P.pack_header(seq, time.time(), 0, sim)
    return P.data_frame(P.PUB, ident, header, PING.topic_field, b"", PING.encode(Ping(n)))


@pytest.fixture
def guarded(sock_dir) -> Iterator[tuple[ipc.Central, str]]:
    """Central with a permission table: only 'pilot*' may send test.Ping, 'clock' keeps time."""
    address = f"ipc://{sock_dir}/central"
    perms = ipc.Permissions(publish={"test.Ping": ("pilot*",)}, clock="clock")
    central = ipc.Central(address, permissions=perms).start()
    try:
        yield central, address
    finally:
        central.stop()


def test_a_frame_claiming_another_modules_identity_is_dropped_and_counted(central_thread):
    central, address = central_thread
    with ipc.Module("victim", address) as victim, ipc.Module("reader", address) as reader:
        got: list[Ping] = []
        reader.subscribe(Ping, lambda m, e: got.append((m.n, e.sender)))
        pump(reader, victim)
        ident = victim._identity  # what an attacker would need, and cannot learn
        # Another connection claiming the victim's identity: its publish and its goodbye.
        attacker = raw_push(address)
        attacker.send(forged_pub(ident, 1, 666))
        attacker.send(P.BYE + ident)
        attacker.close()
        # A second connection with the victim's routing id is refused by ZeroMQ itself.
        twin = raw_push(address, ident)
        twin.send(forged_pub(ident, 2, 667))
        twin.send(P.BYE + ident)
        twin.close()
        assert wait_until(lambda: central.forged[UNREGISTERED] >= 2)
        victim.publish(Ping(1))
        assert wait_until(lambda: got == [(1, "victim")], step=lambda: pump(reader, victim))
        time.sleep(0.2)
        pump(reader, victim)
        assert got == [(1, "victim")]  # nothing forged arrived
        assert "victim" in central.modules  # the forged goodbyes did not disconnect it


def test_an_eavesdropper_hears_nothing_of_the_others(central_thread):
    _central, address = central_thread
    spy = zmq.Context.instance().socket(zmq.DEALER)
    spy.setsockopt(zmq.LINGER, 0)
    spy.connect(address)
    with ipc.Module("a", address) as a, ipc.Module("b", address) as b:
        got: list[int] = []
        b.subscribe(Ping, lambda m, e: got.append(m.n))
        pump(a, b)
        for i in range(20):
            a.publish(Ping(i))
        assert wait_until(lambda: len(got) == 20, step=lambda: pump(a, b))
        # Under the old XPUB, a SUB subscribed to everything got every frame.
        assert spy.poll(300) == 0
    spy.close()


def test_only_the_module_asked_may_answer_and_only_once(central_thread):
    central, address = central_thread
    with (
        ipc.Module("asker", address) as asker,
        ipc.Module("answerer", address) as answerer,
        ipc.Module("forger", address) as forger,
    ):
        gate: list[ipc.Envelope] = []
        answerer.subscribe(Ping, lambda m, e: gate.append(e))  # answers later, by hand
        pump(answerer, asker, forger)
        replies: list[Pong] = []
        asker.query_notify(Ping(7), lambda r, e: replies.append((r, e.sender)), to="answerer")
        assert wait_until(lambda: gate, step=lambda: pump(answerer, asker))
        env = gate[0]
        # The forger answers the asker's query (it guessed the query id) first.
        forger.respond(copy.copy(env), Pong(666, "forger"))
        assert wait_until(lambda: central.forged["forger"] == 1, step=lambda: pump(forger))
        answerer.respond(env, Pong(7, "answerer"))
        again = copy.copy(env)
        again.responded = False
        answerer.respond(again, Pong(8, "answerer"))  # a second answer is not taken either
        assert wait_until(lambda: replies, step=lambda: pump(answerer, asker, forger))
        time.sleep(0.2)
        pump(answerer, asker, forger)
        assert replies == [(Pong(7, "answerer"), "answerer")]
        assert central.forged["answerer"] == 1


def test_rights_to_send_a_topic_and_a_refused_query_is_told_at_once(guarded):
    central, address = guarded
    with (
        ipc.Module("pilot-1", address) as pilot,
        ipc.Module("intruder", address) as intruder,
        ipc.Module("robot", address) as robot,
    ):
        got: list[tuple[int, str]] = []

        def on_ping(m: Ping, e: ipc.Envelope) -> Pong:
            got.append((m.n, e.sender))
            return Pong(m.n)

        robot.subscribe(Ping, on_ping)
        pump(robot, pilot, intruder)
        intruder.publish(Ping(666))
        pilot.publish(Ping(1))
        assert wait_until(lambda: got == [(1, "pilot-1")], step=lambda: pump(robot, pilot))
        assert central.refused["intruder"] == 1
        # A query it may not send fails at once (central says why), not at its timeout.
        t0 = time.monotonic()
        with pytest.raises(ipc.QueryError, match="not permitted"):
            intruder.query(Ping(667), to="robot", timeout=5.0)
        assert time.monotonic() - t0 < 2.0
        answer: list[Pong] = []
        pilot.query_notify(Ping(2), lambda r, e: answer.append(r), to="robot")
        assert wait_until(lambda: answer == [Pong(2)], step=lambda: pump(robot, pilot))
        assert got == [(1, "pilot-1"), (2, "pilot-1")]
        # The bus's own quiescence still balances: refused messages were taken, not lost.
        assert wait_until(
            lambda: ipc.quiescent(pilot.system_counts()), step=lambda: pump(robot, intruder, pilot)
        ), pilot.system_counts()


def test_only_the_clocks_source_moves_anyones_clock(guarded):
    central, address = guarded
    with (
        ipc.Module("clock", address) as clock,
        ipc.Module("forger", address) as forger,
        ipc.Module("pilot", address, clock=ipc.SimClock()) as pilot,
    ):
        pump(pilot, clock, forger)
        clock.publish(ipc.ClockTick(5.0, 250))
        assert wait_until(lambda: pilot.clock.now() == 5.0, step=lambda: pump(pilot, clock))
        # A tick from another, and a message whose header carries a time far ahead.
        forger.publish(ipc.ClockTick(1e9, 1))
        raw = raw_push(address, P.new_identity())
        ident = raw.getsockopt(zmq.ROUTING_ID)
        raw.send(P.HELLO + ident + msgpack.packb(["pilot-raw", {}]))
        raw.send(forged_pub(ident, 1, 1, sim=1e9))
        raw.send(P.BYE + ident)
        raw.close()
        assert wait_until(
            lambda: central.refused["forger"] == 1 and central.refused["pilot-raw"] == 1,
            step=lambda: pump(pilot, forger),
        )
        pump(pilot)
        assert pilot.clock.now() == 5.0
        clock.publish(ipc.ClockTick(5.02, 251))
        assert wait_until(lambda: pilot.clock.now() == 5.02, step=lambda: pump(pilot, clock))


def test_a_permissions_file_is_checked_naming_the_file_and_field(tmp_path):
    good = ipc.Permissions(publish={"sim.Velocity": ("*.controller",)}, clock="simulator")
    path = good.save(tmp_path / "p.json")
    assert ipc.Permissions.load(path) == good
    bad = tmp_path / "bad.json"
    bad.write_text('{"publish": {"sim.Velocity": "*.controller"}}')
    with pytest.raises(ValueError, match=r"bad\.json: .*publish\['sim\.Velocity'\] must be a list"):
        ipc.Permissions.load(bad)
    bad.write_text('{"publsh": {}}')
    with pytest.raises(ValueError, match=r"bad\.json: unknown key\(s\) \['publsh'\]"):
        ipc.Permissions.load(bad)
