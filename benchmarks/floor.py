"""The lockstep floor: a bare pyzmq tick/answer loop with as many processes as a run.

A "simulator" publishes a tick, ``answerers`` processes each answer it, and the next
tick goes when all have answered. Nothing is checked and nothing is computed, so
no lockstep run over as many processes can step faster: ``floor_rtf`` is ticks per
second times the simulated step.
"""

from __future__ import annotations

import multiprocessing as mp
import tempfile
import time

import zmq


def _answerer(addr_tick: str, addr_answer: str, i: int) -> None:
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(addr_tick)
    push = ctx.socket(zmq.PUSH)
    push.connect(addr_answer)
    while True:
        msg = sub.recv()
        if msg == b"stop":
            return
        push.send(msg + b"%d" % i)


def floor_rtf(steps: int, answerers: int, step_s: float = 0.02) -> float:
    """Simulated seconds per wall second of ``steps`` ticks answered by ``answerers``
    processes (spawned, so the caller's state is not forked into them)."""
    d = tempfile.mkdtemp()
    tick, answer = f"ipc://{d}/tick", f"ipc://{d}/answer"
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.bind(tick)
    pull = ctx.socket(zmq.PULL)
    pull.bind(answer)
    spawn = mp.get_context("spawn")
    procs = [spawn.Process(target=_answerer, args=(tick, answer, i)) for i in range(answerers)]
    for p in procs:
        p.start()
    try:
        # Until every answerer is subscribed, ticks are lost: warm up until all answer.
        while True:
            pub.send(b"warm")
            got = set()
            t_end = time.monotonic() + 0.2
            while time.monotonic() < t_end and len(got) < answerers:
                if pull.poll(20):
                    got.add(pull.recv())
            if len(got) == answerers:
                break
        while pull.poll(50):
            pull.recv()
        t0 = time.perf_counter()
        for k in range(steps):
            pub.send(b"t%d" % k)
            for _ in range(answerers):
                pull.recv()
        dt = time.perf_counter() - t0
    finally:
        pub.send(b"stop")
        for p in procs:
            p.join(5)
            if p.is_alive():
                p.kill()
        ctx.destroy(linger=0)
    return steps * step_s / dt
