"""Recording what an executive does, for asserting on the order of events."""

from __future__ import annotations

from tdl import Executive, Node


class Trace:
    """Records every life-cycle event as (who, interval, point); who is the label or name."""

    def __init__(self, ex: Executive) -> None:
        self.events: list[tuple[str, str, str]] = []
        ex.on_event(self._record)

    def _record(self, node: Node, interval: str, point: str) -> None:
        self.events.append((node.label or node.short_name, interval, point))

    def index(self, who: str, interval: str, point: str) -> int:
        """Position of the first such event (fails the test with the trace if it is missing)."""
        key = (who, interval, point)
        assert key in self.events, f"{key} not in trace:\n" + "\n".join(map(str, self.events))
        return self.events.index(key)

    def before(self, a: tuple[str, str, str], b: tuple[str, str, str]) -> bool:
        ia, ib = self.index(*a), self.index(*b)
        print(f"{a} at {ia}, {b} at {ib}")
        return ia < ib

    def has(self, who: str, interval: str, point: str) -> bool:
        return (who, interval, point) in self.events
