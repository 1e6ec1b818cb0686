"""What central keeps for receivers whose sockets are full: a bounded queue each.

IPC's queue-length semantics, per receiver: when its queue is full, its oldest
message is dropped (and counted by the caller), never anyone else's. The bounds
are in frames and in bytes, per receiver and in all, so that neither many small
frames nor a few large ones, nor many receivers that never read, can grow
central without limit.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import zmq

FRAMES = 100_000  # per receiver
BYTES = 8 * 1024 * 1024  # per receiver
TOTAL_BYTES = 64 * 1024 * 1024  # over every receiver


class Backlogs:
    """Per receiver (routing id), the frames its socket could not take yet, in order.

    Each entry carries a flag the caller gives back when the frame is dropped (central's:
    whether it was counted as delivered)."""

    def __init__(
        self, frames: int = FRAMES, bytes_each: int = BYTES, total_bytes: int = TOTAL_BYTES
    ) -> None:
        self.frames, self.bytes_each, self.total_bytes = frames, bytes_each, total_bytes
        self._queues: dict[bytes, deque[tuple[bytes, bool]]] = {}
        self._sizes: dict[bytes, int] = {}
        self.size = 0  # bytes kept, in all

    def __bool__(self) -> bool:
        return bool(self._queues)

    def __contains__(self, rid: bytes) -> bool:
        return rid in self._queues

    def __len__(self) -> int:
        return len(self._queues)

    def queue(self, rid: bytes) -> deque[tuple[bytes, bool]]:
        """A receiver's queue (empty if it has none)."""
        return self._queues.get(rid, deque())

    def push(self, rid: bytes, frame: bytes, flag: bool) -> list[bool]:
        """Keep ``frame`` for ``rid``; returns the flags of the frames dropped for it (its
        oldest first, the new one itself last if even alone it is over a bound)."""
        q = self._queues.setdefault(rid, deque())
        self._sizes.setdefault(rid, 0)
        dropped = []
        n = len(frame)
        while q and (
            len(q) >= self.frames
            or self._sizes[rid] + n > self.bytes_each
            or self.size + n > self.total_bytes
        ):
            old, old_flag = q.popleft()
            self._sizes[rid] -= len(old)
            self.size -= len(old)
            dropped.append(old_flag)
        if n > self.bytes_each or self.size + n > self.total_bytes:
            dropped.append(flag)
            if not q:
                self.forget(rid)
            return dropped
        q.append((frame, flag))
        self._sizes[rid] += n
        self.size += n
        return dropped

    def flush(self, send: Callable[[bytes, bytes], None]) -> dict[bytes, list[bool]]:
        """Send what each receiver's socket takes now (``send(rid, frame)`` raises
        ``zmq.Again`` when full); a receiver gone (any other ZMQError) loses its queue.
        Returns, per receiver, the flags of the frames dropped that way."""
        lost: dict[bytes, list[bool]] = {}
        for rid, q in list(self._queues.items()):
            try:
                while q:
                    send(rid, q[0][0])
                    frame, _ = q.popleft()
                    self._sizes[rid] -= len(frame)
                    self.size -= len(frame)
            except zmq.Again:
                continue
            except zmq.ZMQError:
                lost[rid] = [flag for _, flag in q]
            self.forget(rid)
        return lost

    def forget(self, rid: bytes) -> None:
        """Drop a receiver's queue (it left)."""
        q = self._queues.pop(rid, None)
        size = self._sizes.pop(rid, 0)
        if q is not None:
            self.size -= size
