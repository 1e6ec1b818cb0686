"""The frames central sends a module, routed by kind: one table, as central has its own.

A frame is an identity (16 bytes), a one-byte kind (``ipc.protocol``) and the kind's body.
:class:`FrameRouter` owns the table of kinds to handlers; the module that composes it
gives the handlers and what to do with a frame that cannot be taken. A new kind of frame
is one entry: :meth:`FrameRouter.add`.
"""

from __future__ import annotations

from collections.abc import Callable

from ipc import protocol as P

Handler = Callable[[bytes], None]  # given the whole frame, header included

# What a malformed frame raises while it is parsed: counted and dropped, never let out.
MALFORMED = (ValueError, UnicodeDecodeError, P.HEADER_ERROR)


class FrameRouter:
    """Routes each frame to the handler of its kind.

    Args:
        handlers: kind (``ipc.protocol``'s bytes: ``P.PUB``...) to handler.
        on_bad: called with the error when a frame is of no known kind or its handler
            finds it malformed (:data:`MALFORMED`); the frame is dropped.
    """

    def __init__(self, handlers: dict[bytes, Handler], on_bad: Callable[[Exception], None]):
        self._table: dict[bytes, Handler] = {}
        self._on_bad = on_bad
        for kind, handler in handlers.items():
            self.add(kind, handler)

    def add(self, kind: bytes, handler: Handler) -> None:
        """Route frames of ``kind`` to ``handler``.

        Raises:
            ValueError: ``kind`` is not one byte, or it is routed already.
        """
        if len(kind) != P.PREFIX - P.IDENT_LEN:
            raise ValueError(f"a frame kind is one byte, got {kind!r}")
        if kind in self._table:
            raise ValueError(f"frame kind {kind!r} is routed already")
        self._table[kind] = handler

    @property
    def kinds(self) -> frozenset[bytes]:
        """The kinds routed."""
        return frozenset(self._table)

    def dispatch(self, frame: bytes) -> None:
        """Hand ``frame`` to its kind's handler (an unknown or malformed one to ``on_bad``)."""
        handler = self._table.get(frame[P.IDENT_LEN : P.PREFIX])
        try:
            if handler is None:
                raise ValueError(f"unknown frame kind {frame[P.IDENT_LEN : P.PREFIX]!r}")
            handler(frame)
        except MALFORMED as exc:
            self._on_bad(exc)
