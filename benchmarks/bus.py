"""Bus benchmark: our pub/sub and queries through central, against raw pyzmq, in one run.

Every figure comes from separate processes on this machine:

- raw pub/sub: a pyzmq PUB process and a SUB process, small msgpack messages;
- raw round trip: a DEALER and a ROUTER process echoing msgpack messages;
- bus pub/sub: a publisher module, central and a subscriber module; and the same with
  the publisher sending its burst in ``Module.batch()`` blocks (``pubsub_batched_ratio``:
  not the target's figure, as the raw publisher sends one by one);
- bus query: an asking module, central and a responding module;
- raw broker round trip: the same three processes in bare pyzmq (a ROUTER forwarding
  between two DEALERs), the four hops with nothing else done: the floor of the query's.

The last line of output is a JSON object with the figures and the ratios.
Run: ``python benchmarks/bus.py [--messages N] [--queries N]``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time

import msgpack
import zmq

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import ipc


@ipc.message("bench.Pose")
class Pose:
    robot: str
    x: float
    y: float
    theta: float
    stamp: float


def _sample() -> dict:
    return {"robot": "spar-carrier-1", "x": 1.25, "y": -3.5, "theta": 0.7, "stamp": 12.5}


# ----------------------------------------------------------------- raw floor


def _raw_sub(addr: str, n: int, ready, out) -> None:
    ctx = zmq.Context()
    s = ctx.socket(zmq.SUB)
    s.setsockopt(zmq.RCVHWM, 0)
    s.setsockopt(zmq.SUBSCRIBE, b"")
    s.bind(addr)
    ready.send(True)
    first = None
    for _i in range(n):
        _topic, payload = s.recv_multipart()
        msgpack.unpackb(payload)
        if first is None:
            first = time.perf_counter()
    out.send((n - 1) / (time.perf_counter() - first))


def _raw_pub(addr: str, n: int, go) -> None:
    ctx = zmq.Context()
    p = ctx.socket(zmq.PUB)
    p.setsockopt(zmq.SNDHWM, 0)
    p.connect(addr)
    go.recv()
    time.sleep(0.3)  # the slow-joiner: let the subscription propagate
    m = _sample()
    for _ in range(n):
        p.send_multipart([b"bench.Pose", msgpack.packb(m)])
    time.sleep(0.5)


def raw_pubsub(n: int) -> float:
    addr = f"ipc://{tempfile.mkdtemp()}/raw.sock"
    ready_r, ready_w = mp.Pipe(False)
    out_r, out_w = mp.Pipe(False)
    sub = mp.Process(target=_raw_sub, args=(addr, n, ready_w, out_w))
    sub.start()
    ready_r.recv()
    go_r, go_w = mp.Pipe(False)
    pub = mp.Process(target=_raw_pub, args=(addr, n, go_r))
    pub.start()
    go_w.send(True)
    rate = out_r.recv()
    sub.join()
    pub.join()
    return rate


def _raw_echo(addr: str, ready) -> None:
    ctx = zmq.Context()
    r = ctx.socket(zmq.ROUTER)
    r.bind(addr)
    ready.send(True)
    while True:
        ident, payload = r.recv_multipart()
        if payload == b"stop":
            return
        r.send_multipart([ident, msgpack.packb(msgpack.unpackb(payload))])


def _ask_raw(d: zmq.Socket, n: int) -> list[float]:
    """Round trips of a raw DEALER (us; the first 100 not counted), then "stop"."""
    m = _sample()
    samples = []
    for i in range(n + 100):
        t0 = time.perf_counter()
        d.send(msgpack.packb(m))
        msgpack.unpackb(d.recv())
        if i >= 100:
            samples.append((time.perf_counter() - t0) * 1e6)
    d.send(b"stop")
    return samples


def raw_rtt(n: int) -> list[float]:
    addr = f"ipc://{tempfile.mkdtemp()}/rtt.sock"
    ready_r, ready_w = mp.Pipe(False)
    echo = mp.Process(target=_raw_echo, args=(addr, ready_w))
    echo.start()
    ready_r.recv()
    ctx = zmq.Context()
    d = ctx.socket(zmq.DEALER)
    d.connect(addr)
    samples = _ask_raw(d, n)
    echo.join()
    d.close(0)
    ctx.term()
    return samples


def _raw_broker(addr: str, ready) -> None:
    """A bare ROUTER that forwards each asker's frame to the one responder and its answer
    back: the four hops of a query through central, with nothing else done."""
    ctx = zmq.Context()
    r = ctx.socket(zmq.ROUTER)
    r.bind(addr)
    ready.send(True)
    responder = None
    while True:
        ident, payload = r.recv_multipart()
        if payload == b"responder":
            responder = ident
        elif payload == b"stop":
            r.send_multipart([responder, b"stop"])
            return
        elif ident == responder:  # an answer: the asker's routing id, then the payload
            r.send_multipart([payload[:5], payload[5:]])
        else:
            r.send_multipart([responder, ident + payload])


def _raw_responder(addr: str, ready) -> None:
    ctx = zmq.Context()
    d = ctx.socket(zmq.DEALER)
    d.connect(addr)
    d.send(b"responder")
    ready.send(True)
    while True:
        frame = d.recv()
        if frame == b"stop":
            return
        d.send(frame[:5] + msgpack.packb(msgpack.unpackb(frame[5:])))


def raw_broker_rtt(n: int) -> list[float]:
    """Round trips through a bare pyzmq broker (three processes, four hops): the floor of a
    query through central on this machine, beside the two-hop raw round trip."""
    addr = f"ipc://{tempfile.mkdtemp()}/broker.sock"
    ready_r, ready_w = mp.Pipe(False)
    broker = mp.Process(target=_raw_broker, args=(addr, ready_w))
    broker.start()
    ready_r.recv()
    resp_r, resp_w = mp.Pipe(False)
    responder = mp.Process(target=_raw_responder, args=(addr, resp_w))
    responder.start()
    resp_r.recv()
    time.sleep(0.2)  # the responder's hello reaches the broker first
    ctx = zmq.Context()
    d = ctx.socket(zmq.DEALER)
    d.setsockopt(zmq.ROUTING_ID, b"asker")  # 5 bytes: the broker's answers split there
    d.connect(addr)
    samples = _ask_raw(d, n)
    broker.join()
    responder.join()
    d.close(0)
    ctx.term()
    return samples


# ----------------------------------------------------------------------- ours


def _central(addr: str, ready, stop) -> None:
    c = ipc.Central(addr, context=zmq.Context())
    ready.send(True)
    import threading

    threading.Thread(target=lambda: (stop.recv(), c.stop()), daemon=True).start()
    c.run()


def _bus_sub(addr: str, n: int, ready, out) -> None:
    bus = ipc.Module("bench-sub", addr, context=zmq.Context())
    times: list[float] = []
    bus.subscribe(Pose, lambda msg, env: times.append(time.perf_counter()))
    bus.listen(0.2)
    ready.send(True)
    while len(times) < n:
        bus.listen(1.0)
    out.send((n - 1) / (times[-1] - times[0]))
    bus.close()


def _bus_pub(addr: str, n: int, go, batched: bool = False) -> None:
    bus = ipc.Module("bench-pub", addr, context=zmq.Context())
    go.recv()
    m = Pose(**_sample())
    if batched:  # Module.batch(): a burst sent P.BATCH_FRAMES messages a frame
        k = ipc.protocol.BATCH_FRAMES
        for i in range(0, n, k):
            with bus.batch():
                for _ in range(min(k, n - i)):
                    bus.publish(m)
    else:
        for _ in range(n):
            bus.publish(m)
    bus.listen(0.5)
    bus.close()


def _bus_responder(addr: str, ready) -> None:
    bus = ipc.Module("bench-responder", addr, context=zmq.Context())
    done = []

    def answer(msg: Pose, env: ipc.Envelope) -> Pose:
        if msg.robot == "stop":
            done.append(True)
        return msg

    bus.subscribe(Pose, answer)
    bus.listen(0.2)
    ready.send(True)
    bus.dispatch(until=lambda: bool(done))
    bus.listen(0.2)
    bus.close()


def _start_central(addr: str):
    ready_r, ready_w = mp.Pipe(False)
    stop_r, stop_w = mp.Pipe(False)
    proc = mp.Process(target=_central, args=(addr, ready_w, stop_r))
    proc.start()
    ready_r.recv()
    return proc, stop_w


def bus_pubsub(n: int, batched: bool = False) -> float:
    addr = f"ipc://{tempfile.mkdtemp()}/central.sock"
    central, stop = _start_central(addr)
    ready_r, ready_w = mp.Pipe(False)
    out_r, out_w = mp.Pipe(False)
    sub = mp.Process(target=_bus_sub, args=(addr, n, ready_w, out_w))
    sub.start()
    ready_r.recv()
    go_r, go_w = mp.Pipe(False)
    pub = mp.Process(target=_bus_pub, args=(addr, n, go_r, batched))
    pub.start()
    go_w.send(True)
    rate = out_r.recv()
    sub.join()
    pub.join()
    stop.send(True)
    central.join()
    return rate


def bus_query_rtt(n: int) -> list[float]:
    addr = f"ipc://{tempfile.mkdtemp()}/central.sock"
    central, stop = _start_central(addr)
    ready_r, ready_w = mp.Pipe(False)
    responder = mp.Process(target=_bus_responder, args=(addr, ready_w))
    responder.start()
    ready_r.recv()
    bus = ipc.Module("bench-asker", addr, context=zmq.Context())
    m = Pose(**_sample())
    samples = []
    for i in range(n + 100):
        t0 = time.perf_counter()
        bus.query(m, timeout=5.0)
        if i >= 100:
            samples.append((time.perf_counter() - t0) * 1e6)
    bus.publish(Pose("stop", 0, 0, 0, 0))
    bus.query(Pose("stop", 0, 0, 0, 0), timeout=5.0)
    responder.join()
    bus.close()
    stop.send(True)
    central.join()
    return samples


def _pct(samples: list[float], q: float) -> float:
    s = sorted(samples)
    return s[min(len(s) - 1, int(q * len(s)))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--queries", type=int, default=3_000)
    ap.add_argument("--rounds", type=int, default=3, help="best of N rounds for throughput")
    ap.add_argument("--rtt-rounds", type=int, default=3, help="best of N rounds for round trips")
    args = ap.parse_args()
    mp.set_start_method("spawn")

    raw_rates, bus_rates, batched_rates = [], [], []
    for r in range(args.rounds):
        # Interleave floor and ours, so drift in machine load hits both alike.
        raw_rates.append(raw_pubsub(args.messages))
        bus_rates.append(bus_pubsub(args.messages))
        batched_rates.append(bus_pubsub(args.messages, batched=True))
        print(
            f"round {r + 1}: raw pub/sub {raw_rates[-1]:,.0f} msg/s, "
            f"bus pub/sub {bus_rates[-1]:,.0f} msg/s, "
            f"in batches of {ipc.protocol.BATCH_FRAMES} {batched_rates[-1]:,.0f} msg/s",
            flush=True,
        )
    raw, broker, ours = [], [], []
    for r in range(args.rtt_rounds):
        raw += raw_rtt(args.queries)
        broker += raw_broker_rtt(args.queries)
        ours += bus_query_rtt(args.queries)
        print(
            f"round {r + 1}: raw round trip p50 {_pct(raw, 0.5):.0f} us; "
            f"through a bare broker {_pct(broker, 0.5):.0f} us; "
            f"bus query p50 {_pct(ours, 0.5):.0f} us (pooled so far)",
            flush=True,
        )
    raw_p50, bus_p50, bus_p99 = _pct(raw, 0.5), _pct(ours, 0.5), _pct(ours, 0.99)
    broker_p50 = _pct(broker, 0.5)
    print(
        f"raw round trip p50 {raw_p50:.0f} us; through a bare broker {broker_p50:.0f} us; "
        f"bus query p50 {bus_p50:.0f} us, p99 {bus_p99:.0f} us"
    )
    raw_rate = max(raw_rates) if raw_rates else float("nan")
    bus_rate = max(bus_rates) if bus_rates else float("nan")
    result = {
        "raw_pubsub_msgs_per_s": round(raw_rate) if raw_rates else None,
        "bus_pubsub_msgs_per_s": round(bus_rate) if bus_rates else None,
        "pubsub_ratio": round(bus_rate / raw_rate, 3) if raw_rates else None,
        # The publisher sending in Module.batch() blocks: not the target's figure (the
        # raw publisher sends one by one), what a burst can have.
        "bus_pubsub_batched_msgs_per_s": round(max(batched_rates)) if batched_rates else None,
        "pubsub_batched_ratio": round(max(batched_rates) / raw_rate, 3) if raw_rates else None,
        "raw_rtt_us_p50": round(raw_p50, 1),
        "raw_rtt_us_p99": round(_pct(raw, 0.99), 1),
        "bus_query_rtt_us_p50": round(bus_p50, 1),
        "bus_query_rtt_us_p99": round(bus_p99, 1),
        "rtt_ratio_p50": round(bus_p50 / raw_p50, 3),
        # Four hops through three processes with nothing done at the broker, against the
        # same two-hop round trip: the floor of rtt_ratio_p50 on this machine (its two
        # cores run six busy threads here, against four in the raw round trip).
        "raw_broker_rtt_us_p50": round(broker_p50, 1),
        "raw_broker_rtt_ratio_p50": round(broker_p50 / raw_p50, 3),
        "rtt_over_raw_broker_p50": round(bus_p50 / broker_p50, 3),
        # Issue #16's targets: pub/sub at least 0.9 of raw, a query at most 2.3 round trips.
        "targets_met": bool(bus_rate >= 0.9 * raw_rate and bus_p50 <= 2.3 * raw_p50),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
