"""A module's inbox: what counts for quiescence and what does not (direct queries)."""

from __future__ import annotations

from ipc.inbox import PEER, QUERY_ID, Inbox


def _push(inbox: Inbox, topic: bytes, asker: str, qid: int) -> None:
    inbox.push(b"q", topic, asker, qid, 0.0, qid, b"", 0.0)


def test_direct_queries_wait_beside_routed_ones_without_counting() -> None:
    inbox = Inbox()
    inbox.configure(b"t?", None, 5)
    inbox.configure(b"t!", None, 5, counted=False)
    _push(inbox, b"t?", "a", 1)
    _push(inbox, b"t!", "b", 2)
    _push(inbox, b"t?", "a", 3)
    assert (len(inbox), inbox.uncounted) == (3, 1)
    # One priority: the order of arrival, across the two queues.
    assert [inbox.pop()[QUERY_ID] for _ in range(3)] == [1, 2, 3]
    assert (len(inbox), inbox.uncounted, inbox.dropped) == (0, 0, 0)


def test_forgetting_a_queue_counts_only_what_counts_and_returns_what_it_held() -> None:
    inbox = Inbox()
    inbox.configure(b"t?", None, 0)
    inbox.configure(b"t!", None, 0, counted=False)
    for qid in (1, 2):
        _push(inbox, b"t?", "a", qid)
        _push(inbox, b"t!", "b", qid + 10)
    held = inbox.forget(b"t!")
    assert [(i[PEER], i[QUERY_ID]) for i in held] == [("b", 11), ("b", 12)]
    assert (len(inbox), inbox.uncounted, inbox.dropped) == (2, 0, 0)
    assert len(inbox.forget(b"t?")) == 2
    assert (len(inbox), inbox.dropped) == (0, 2)
    assert inbox.forget(b"nothing") == []
