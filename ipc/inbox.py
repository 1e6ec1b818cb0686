"""A module's incoming data messages: per-message queue lengths and priorities.

Each message name has its own queue. A queue with a length drops its oldest
message when full (length 1 keeps only the newest: the paper's latency
defense for poses). Dispatch takes the highest priority first and, within a
priority, the order of arrival, across all queues.

In canonical mode (for lockstep runs) the order within a priority is by
(sender, sequence number) instead of arrival, so that what a module does
does not depend on how the operating system interleaved its senders.

A queued message is a plain tuple (:data:`Incoming`), not an object: a module takes
everything that has arrived (up to 10,000 frames) before it dispatches, and a tuple of
bytes, strings and numbers costs a third of a slotted object to make and is dropped
from the garbage collector's tracking at its first collection, where thousands of
objects waiting in queues made every older-generation collection longer (issue #16,
``docs/performance.md``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from operator import itemgetter

# One received data message, still encoded (decoding waits until dispatch):
# (arrival, kind, topic, peer, seq, sent_at, query_id, payload, received_at). ``peer`` is
# the sender (a publish or query) or the responder (a reply); ``arrival`` its order of
# arrival at this module.
Incoming = tuple[int, bytes, bytes, str, int, float, int, bytes, float]
ARRIVAL, KIND, TOPIC, PEER, SEQ, QUERY_ID = 0, 1, 2, 3, 4, 6
_canonical_key = itemgetter(PEER, SEQ)


@dataclass(slots=True)
class _Queue:
    priority: int
    items: deque[Incoming] = field(default_factory=deque)
    counted: bool = True  # its messages count for quiescence (not: direct queries)


class Inbox:
    """Queues of incoming data messages, one per message name."""

    def __init__(self, canonical: bool = False) -> None:
        self.canonical = canonical
        self._queues: dict[bytes, _Queue] = {}
        self._arrivals = 0
        self._size = 0
        self.dropped = 0  # counted messages dropped (full queues, forgotten ones)
        self.uncounted = 0  # messages waiting in queues that do not count (direct queries)

    def configure(
        self, topic: bytes, length: int | None, priority: int, counted: bool = True
    ) -> None:
        """Set the queue length (None: unbounded) and priority of one message name
        (``counted``: its messages count for quiescence; an uncounted queue is unbounded)."""
        if length is not None and length < 1:
            raise ValueError(f"queue length must be >= 1 or None, got {length}")
        if length is not None and not counted:
            raise ValueError("a queue that does not count drops nothing: its length is None")
        q = self._queues.get(topic)
        old = list(q.items) if q else []
        items: deque[Incoming] = deque(maxlen=length)
        items.extend(old)
        self.dropped += len(old) - len(items)
        self._size -= len(old) - len(items)
        self._queues[topic] = _Queue(priority, items, counted)

    def forget(self, topic: bytes) -> list[Incoming]:
        """Drop a message name's queue (after unsubscribing); return what it held."""
        q = self._queues.pop(topic, None)
        if q is None:
            return []
        self._size -= len(q.items)
        if q.counted:
            self.dropped += len(q.items)
        else:
            self.uncounted -= len(q.items)
        return list(q.items)

    def push(
        self,
        kind: bytes,
        topic: bytes,
        peer: str,
        seq: int,
        sent_at: float,
        query_id: int,
        payload: bytes,
        received_at: float,
    ) -> None:
        """Queue a message; if its queue is full the oldest is dropped (and counted)."""
        q = self._queues.get(topic)
        if q is None:
            # Not subscribed (e.g. a message in flight while unsubscribing): drop it.
            self.dropped += 1
            return
        self._arrivals += 1
        items = q.items
        if items.maxlen is not None and len(items) == items.maxlen:
            self.dropped += 1
            self._size -= 1
        items.append(
            (self._arrivals, kind, topic, peer, seq, sent_at, query_id, payload, received_at)
        )
        self._size += 1
        if not q.counted:
            self.uncounted += 1

    def sort_canonical(self) -> None:
        """Order every queue by (sender, sequence number) (canonical mode, after a drain)."""
        for q in self._queues.values():
            if len(q.items) > 1:
                q.items = deque(sorted(q.items, key=_canonical_key), q.items.maxlen)

    def pop(self) -> Incoming | None:
        """The next message to dispatch, or None when all queues are empty."""
        if self._size == 0:
            return None
        best: _Queue | None = None
        if self.canonical:
            best_key: tuple[int, str, int] = (0, "", 0)
            for q in self._queues.values():
                if q.items:
                    head = q.items[0]
                    key = (-q.priority, head[PEER], head[SEQ])
                    if best is None or key < best_key:
                        best, best_key = q, key
        else:  # compared field by field: no key tuple made per queue
            best_priority, best_arrival = 0, 0
            for q in self._queues.values():
                if q.items:
                    arrival = q.items[0][ARRIVAL]
                    if (
                        best is None
                        or q.priority > best_priority
                        or (q.priority == best_priority and arrival < best_arrival)
                    ):
                        best, best_priority, best_arrival = q, q.priority, arrival
        assert best is not None
        self._size -= 1
        if not best.counted:
            self.uncounted -= 1
        return best.items.popleft()

    def __len__(self) -> int:
        return self._size
