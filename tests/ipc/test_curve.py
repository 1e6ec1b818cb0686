"""CURVE on TCP: only the keys in central's folder get in, each only under its own names."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zmq

import ipc
from ipc import protocol as P
from tests.conftest import wait_until
from tests.ipc.msgs import Ping


@pytest.fixture
def curve_central(tmp_path) -> Iterator[tuple[ipc.Central, str, Path]]:
    keys = tmp_path / "keys"
    ipc.make_keys(keys, ["alice", "c1"])
    # An address other hosts could reach: allowed without --insecure, since CURVE is on.
    central = ipc.Central("tcp://0.0.0.0:0", keys=keys).start()
    port = central.address.rpartition(":")[2]
    try:
        yield central, f"tcp://127.0.0.1:{port}", keys
    finally:
        central.stop()


def test_a_permitted_module_works_and_its_key_names_it(curve_central) -> None:
    central, address, keys = curve_central
    assert (keys.stat().st_mode & 0o777) == 0o700
    assert (keys / "alice.key_secret").stat().st_mode & 0o777 == 0o600
    with (
        ipc.Module("alice", address, keys=keys) as alice,
        ipc.Module("c1.controller", address, keys=keys) as ctl,  # the robot's key, c1.*
    ):
        got: list[int] = []
        ctl.subscribe(Ping, lambda m, e: got.append(m.n))
        ctl.listen(0.05)
        alice.publish(Ping(1))
        assert wait_until(lambda: got == [1], step=lambda: (ctl.listen(0.01), alice.listen(0)))
        assert central.modules == ["alice", "c1.controller"]


def test_a_key_takes_only_its_own_names(curve_central) -> None:
    _central, address, keys = curve_central
    # c1's key (found for 'c1.leader' by its prefix) cannot register 'leader'...
    (keys / "leader.key_secret").symlink_to(keys / "c1.key_secret")
    with pytest.raises(ipc.ConnectError, match="the key 'c1' may not take the name 'leader'"):
        ipc.Module("leader", address, keys=keys, connect_timeout=3)
    # ...and a module with no key of its own in the folder is told which it looked for.
    with pytest.raises(ipc.ConnectError, match=r"looked for bob\.key_secret"):
        ipc.Module("bob", address, keys=keys)


def test_an_unauthenticated_or_unknown_client_gets_nothing(curve_central, tmp_path) -> None:
    central, address, keys = curve_central
    # No keys at all: the handshake fails, central never hears its hello.
    with pytest.raises(ipc.ConnectError, match="did not answer"):
        ipc.Module("mallory", address, connect_timeout=1.5)
    # Keys of its own, not in central's folder.
    other = tmp_path / "other"
    ipc.make_keys(other, ["mallory"])
    (other / "central.key").unlink()
    (other / "central.key").symlink_to(keys / "central.key")  # central's public key is public
    with pytest.raises(ipc.ConnectError, match="did not answer"):
        ipc.Module("mallory", address, keys=other, connect_timeout=1.5)
    # A raw client speaking plain ZeroMQ: nothing reaches central, nothing comes back.
    raw = zmq.Context.instance().socket(zmq.DEALER)
    raw.setsockopt(zmq.LINGER, 0)
    raw.connect(address)
    ident = P.new_identity()
    raw.send(P.HELLO + ident + b"\x92\xa7mallory\x80")
    time.sleep(0.3)
    assert raw.poll(300) == 0
    raw.close()
    assert central.modules == [] and not central.bad and not central.forged


def test_a_network_facing_central_without_keys_is_refused_unless_asked() -> None:
    with pytest.raises(ValueError, match="give it keys"):
        ipc.Central("tcp://0.0.0.0:0")


def test_a_module_with_keys_neither_offers_nor_asks_directly(curve_central) -> None:
    """Direct connections are plaintext (ipc/direct.py): refused, not silently unencrypted."""
    _, address, keys = curve_central
    with ipc.Module("alice", address, keys=keys) as alice:
        with pytest.raises(ipc.IpcError, match="CURVE keys; direct connections are plaintext"):
            alice.offer_direct()
        with pytest.raises(ipc.IpcError, match="CURVE keys; direct connections are plaintext"):
            alice.query(Ping(1), timeout=1, direct=True)


@pytest.mark.parametrize("what", ["folder", "secret"])
def test_central_refuses_keys_that_others_may_read(tmp_path, what) -> None:
    """As ssh refuses a private key that is not private: a folder open to others (0755),
    or a secret key readable by them (0644), stops central before it listens, naming the
    file and the fix."""
    keys = tmp_path / "keys"
    ipc.make_keys(keys, ["alice"])
    loose = keys if what == "folder" else keys / "alice.key_secret"
    loose.chmod(0o755 if what == "folder" else 0o644)
    with pytest.raises(ValueError, match=rf"{loose.name}.*mode 0(755|644).*chmod"):
        ipc.Central("tcp://127.0.0.1:0", keys=keys)
    loose.chmod(0o700 if what == "folder" else 0o600)
    central = ipc.Central("tcp://127.0.0.1:0", keys=keys).start()  # private again: it starts
    central.stop()
