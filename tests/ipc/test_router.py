"""The frames central sends a module are routed by a table: a new kind is one entry."""

from __future__ import annotations

import pytest

import ipc
from ipc import protocol as P
from ipc.router import FrameRouter


def test_a_new_frame_kind_is_one_entry_in_the_table(sock_dir) -> None:
    address = f"ipc://{sock_dir}/c"
    central = ipc.Central(address).start()
    try:
        with ipc.Module("a", address) as a:
            got: list[bytes] = []
            assert b"~" not in a.frames.kinds and P.PUB in a.frames.kinds
            a.frames.add(b"~", lambda frame: got.append(frame[P.PREFIX :]))
            before = a.counts.bad
            # As central's socket hands it over: identity, kind, body.
            a.frames.dispatch(P.BROADCAST + b"~" + b"hello")
            assert got == [b"hello"] and a.counts.bad == before
            a.frames.dispatch(P.BROADCAST + b"^" + b"nobody routes this")  # counted, dropped
            assert a.counts.bad == before + 1 and got == [b"hello"]
            with pytest.raises(ValueError, match="routed already"):
                a.frames.add(P.PUB, lambda frame: None)
    finally:
        central.stop()


def test_a_handler_that_finds_its_frame_malformed_drops_it() -> None:
    bad: list[Exception] = []

    def strict(frame: bytes) -> None:
        frame[P.PREFIX :].decode()  # not UTF-8: UnicodeDecodeError

    router = FrameRouter({b"s": strict}, bad.append)
    router.dispatch(P.BROADCAST + b"s" + b"\xff\xfe")
    assert len(bad) == 1 and isinstance(bad[0], UnicodeDecodeError)
    with pytest.raises(ValueError, match="one byte"):
        router.add(b"xy", strict)
