"""Work a module does from its own loop, not in a handler, still belongs to the lockstep step
that caused it: ``on_idle`` and ``hold_idle_while`` (the planner's and TDL's way).

A clock module publishes ``Hop(k)`` and waits for quiescence, as the simulator's lockstep
barrier does; a worker in another thread answers ``Done(k)``, but from its loop, after a
second look at the bus with nothing new (the extra ``listen`` a process's loop makes, as an
executive's ``step(0)`` did in the planner's). Answered that way alone, the answer misses
the step: the barrier closes on the worker's idle report before the answer leaves. Each
way of holding the report must put every answer in its own step.
"""

from __future__ import annotations

import threading
import time

import ipc
from tests.ipc.msgs import Done, Hop

STEPS = 30


def late_answers(address: str, hold: str) -> list[int]:
    """Run STEPS lockstep steps against a worker that answers from its loop, holding its
    idle report as ``hold`` says ("none", "on_idle", "hold"); the steps whose answer had
    not arrived when the barrier closed."""
    stop = threading.Event()
    ready = threading.Event()

    def worker() -> None:
        with ipc.Module("worker", address) as bus:
            todo: list[int] = []
            bus.subscribe(Hop, lambda m, e: todo.append(m.n))

            def answer() -> None:
                while todo:
                    bus.publish(Done(todo.pop(0)))

            if hold == "on_idle":
                bus.on_idle(answer)
            elif hold == "hold":
                bus.hold_idle_while(lambda: bool(todo))
            bus.listen(0.1)
            ready.set()
            while not stop.is_set():
                bus.listen(0.05)
                bus.listen(0)  # nothing new: the worker reports idle here
                time.sleep(0.01)  # the loop's own work, before it answers
                answer()

    thread = threading.Thread(target=worker, daemon=True)
    thread.start()
    late: list[int] = []
    try:
        assert ready.wait(5)
        with ipc.Module("clock", address) as bus:
            done: list[int] = []
            bus.subscribe(Done, lambda m, e: done.append(m.n))
            bus.listen(0.2)
            for k in range(STEPS):
                bus.publish(Hop(k))
                bus.await_quiet(timeout=5)
                if k not in done:
                    late.append(k)
    finally:
        stop.set()
        thread.join(5)
    return late


def test_an_answer_from_the_loop_misses_its_step_unless_the_idle_report_waits(
    central_thread,
) -> None:
    _, address = central_thread
    # The way the planner answered before: most steps close without the answer.
    assert len(late_answers(address, "none")) > STEPS // 2
    # Each way of holding the idle report: every answer in the step of its Hop.
    assert late_answers(address, "on_idle") == []
    assert late_answers(address, "hold") == []


def test_an_on_idle_callback_that_raises_is_counted_and_the_module_goes_on(
    central_thread,
) -> None:
    _, address = central_thread
    with ipc.Module("a", address) as bus:
        calls: list[int] = []

        def broken() -> None:
            calls.append(1)
            raise RuntimeError("a bug in the callback")

        bus.on_idle(broken)
        bus.listen(0.05)
        bus.listen(0)
        assert len(calls) >= 2 and bus.counts.handler_errors == len(calls)
