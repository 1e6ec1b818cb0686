"""A module's incoming data messages: per-message queue lengths and priorities.

Each message name has its own queue. A queue with a length drops its oldest
message when full (length 1 keeps only the newest: the paper's latency
defense for poses). Dispatch takes the highest priority first and, within a
priority, the order of arrival, across all queues.

In canonical mode (for lockstep runs) the order within a priority is by
(sender, sequence number) instead of arrival, so that what a module does
does not depend on how the operating system interleaved its senders.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any


@dataclass(slots=True)
class Incoming:
    """One received data message, still encoded (decoding waits until dispatch)."""

    kind: bytes
    topic: bytes
    peer: str  # the sender (a publish or query) or the responder (a reply)
    seq: int
    sent_at: float
    query_id: int
    payload: bytes
    received_at: float
    arrival: int = 0
    extra: Any = None


@dataclass(slots=True)
class _Queue:
    priority: int
    items: deque[Incoming] = field(default_factory=deque)


class Inbox:
    """Queues of incoming data messages, one per message name."""

    def __init__(self, canonical: bool = False) -> None:
        self.canonical = canonical
        self._queues: dict[bytes, _Queue] = {}
        self._arrivals = 0
        self._size = 0
        self.dropped = 0

    def configure(self, topic: bytes, length: int | None, priority: int) -> None:
        """Set the queue length (None: unbounded) and priority of one message name."""
        if length is not None and length < 1:
            raise ValueError(f"queue length must be >= 1 or None, got {length}")
        q = self._queues.get(topic)
        old = list(q.items) if q else []
        items: deque[Incoming] = deque(maxlen=length)
        items.extend(old)
        self.dropped += len(old) - len(items)
        self._size -= len(old) - len(items)
        self._queues[topic] = _Queue(priority, items)

    def forget(self, topic: bytes) -> int:
        """Drop a message name's queue (after unsubscribing); return how many were dropped."""
        q = self._queues.pop(topic, None)
        n = len(q.items) if q else 0
        self._size -= n
        self.dropped += n
        return n

    def push(self, item: Incoming) -> None:
        """Queue a message; if its queue is full the oldest is dropped (and counted)."""
        q = self._queues.get(item.topic)
        if q is None:
            # Not subscribed (e.g. a message in flight while unsubscribing): drop it.
            self.dropped += 1
            return
        self._arrivals += 1
        item.arrival = self._arrivals
        items = q.items
        if items.maxlen is not None and len(items) == items.maxlen:
            self.dropped += 1
            self._size -= 1
        items.append(item)
        self._size += 1

    def sort_canonical(self) -> None:
        """Order every queue by (sender, sequence number) (canonical mode, after a drain)."""
        for q in self._queues.values():
            if len(q.items) > 1:
                q.items = deque(sorted(q.items, key=lambda m: (m.peer, m.seq)), q.items.maxlen)

    def pop(self) -> Incoming | None:
        """The next message to dispatch, or None when all queues are empty."""
        if self._size == 0:
            return None
        best: _Queue | None = None
        best_key: tuple[Any, ...] = ()
        for q in self._queues.values():
            if not q.items:
                continue
            head = q.items[0]
            key = (
                (-q.priority, head.peer, head.seq)
                if self.canonical
                else (-q.priority, head.arrival)
            )
            if best is None or key < best_key:
                best, best_key = q, key
        assert best is not None
        self._size -= 1
        return best.items.popleft()

    def __len__(self) -> int:
        return self._size
