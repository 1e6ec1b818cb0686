"""Bus benchmark: our pub/sub and queries through central, against raw pyzmq, in one run.

Every figure comes from separate processes on this machine:

- raw pub/sub: a pyzmq PUB process and a SUB process, small msgpack messages;
- raw round trip: a DEALER and a ROUTER process echoing msgpack messages;
- bus pub/sub: a publisher module, central and a subscriber module; and the same with
  the publisher sending its burst in ``Module.batch()`` blocks (``pubsub_batched_ratio``:
  not the target's figure, as the raw publisher sends one by one);
- bus query: an asking module, central and a responding module;
- direct bus query: the same asker and responder, the query asked with ``direct=True``
  (``ipc/direct.py``: from the asker to the responder's own socket, an ``ipc://`` one
  as the raw round trip's, and back, central giving the route once);
- raw broker round trip: the same three processes in bare pyzmq (a ROUTER forwarding
  between two DEALERs), the four hops with nothing else done: the floor of the query's.

The last line of output is a JSON object with the figures and the ratios.
Then a timeline of one query (``query_timeline``), routed and asked directly: the median
of each span between the stamps the processes take as a frame reaches or leaves their
Python, so that the hops and our Python are told apart.

Run: ``python benchmarks/bus.py [--messages N] [--queries N] [--timeline N]``.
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
from benchmarks.stats import percentile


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


def _bus_responder(addr: str, ready, direct: str = "") -> None:
    bus = ipc.Module("bench-responder", addr, context=zmq.Context())
    if direct:
        bus.offer_direct(direct)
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


def bus_query_rtt(n: int, direct: bool = False) -> list[float]:
    """Round trips of ``n`` queries (after 100 unmeasured), routed or ``direct``."""
    where = tempfile.mkdtemp()
    addr = f"ipc://{where}/central.sock"
    central, stop = _start_central(addr)
    ready_r, ready_w = mp.Pipe(False)
    at = f"ipc://{where}/direct.sock" if direct else ""
    responder = mp.Process(target=_bus_responder, args=(addr, ready_w, at))
    responder.start()
    ready_r.recv()
    bus = ipc.Module("bench-asker", addr, context=zmq.Context())
    m = Pose(**_sample())
    samples = []
    for i in range(n + 100):
        t0 = time.perf_counter()
        bus.query(m, timeout=5.0, direct=direct)
        if i >= 100:
            samples.append((time.perf_counter() - t0) * 1e6)
    bus.publish(Pose("stop", 0, 0, 0, 0))
    bus.query(Pose("stop", 0, 0, 0, 0), timeout=5.0)
    responder.join()
    bus.close()
    stop.send(True)
    central.join()
    return samples


# ------------------------------------------------------------------ timeline

# Where a query's time goes: each process stamps (perf_counter: CLOCK_MONOTONIC, one clock
# for every process of this machine) when a frame reaches its Python and when it hands one
# to ZeroMQ; the asker also when it asks and when query() returns. The spans between
# stamps of different processes are hops (ZeroMQ's threads, the kernel, the wake-ups);
# those within one process are our Python. The stamps cost about a microsecond each.
_TIMELINE = (
    ("asker: query() to its send", "python"),
    ("hop 1: asker to central", "hop"),
    ("central: the query", "python"),
    ("hop 2: central to responder", "hop"),
    ("responder: to its handler", "python"),
    ("responder: handler to its send", "python"),
    ("hop 3: responder to central", "hop"),
    ("central: the reply", "python"),
    ("hop 4: central to asker", "hop"),
    ("asker: reply to query()'s return", "python"),
)
_STAMPS = ("A.t0", "A.send", "C.in", "C.send", "R.recv", "R.handler", "R.send", "C.in")
_STAMPS += ("C.send", "A.recv", "A.t1")
# The same query asked directly (ipc/direct.py): two hops, central out of the path.
_DIRECT_TIMELINE = (
    ("asker: query() to its send", "python"),
    ("hop 1: asker to responder", "hop"),
    ("responder: to its handler", "python"),
    ("responder: handler to its send", "python"),
    ("hop 2: responder to asker", "hop"),
    ("asker: reply to query()'s return", "python"),
)
_DIRECT_STAMPS = ("A.t0", "A.send", "R.recv", "R.handler", "R.send", "A.recv", "A.t1")


def _stamp_sends(log: list, who: str) -> None:
    """Stamp every frame handed to ZeroMQ by this process's bus (ipc.wire)."""
    send_to, send = ipc.wire.send_to, ipc.wire.send

    def timed_send_to(sock: zmq.Socket, rid: bytes, frame: bytes) -> None:
        log.append((who + ".send", time.perf_counter()))
        send_to(sock, rid, frame)

    def timed_send(sock: zmq.Socket, frame: bytes, flags: int = 0) -> None:
        log.append((who + ".send", time.perf_counter()))
        send(sock, frame, flags)

    ipc.wire.send_to, ipc.wire.send = timed_send_to, timed_send


def _stamp_arrivals(bus: ipc.Module, log: list, who: str) -> None:
    """Stamp every frame a module takes from its socket."""
    drain = bus._drain

    def timed_drain(first: bytes | None = None, limit: int = 10_000, until=None) -> None:
        log.append((who + ".recv", time.perf_counter()))
        drain(first, limit, until)

    bus._drain = timed_drain  # type: ignore[method-assign]


def _stamp_direct_arrivals(bus: ipc.Module, log: list, who: str) -> None:
    """Stamp every time a module takes from its direct sockets (its readers for them)."""
    socks = list(bus._links.socks.values())
    for sock, handler in [(s, bus._on_direct_replies) for s in socks] + (
        [(bus._direct.sock, bus._on_direct_queries)] if bus._direct is not None else []
    ):

        def timed(source: zmq.Socket, handler=handler) -> None:
            log.append((who + ".recv", time.perf_counter()))
            handler(source)

        bus.add_reader(sock, timed)


def _timed_central(addr: str, ready, out) -> None:
    c = ipc.Central(addr, context=zmq.Context())
    log: list = []
    _stamp_sends(log, "C")
    on_frame = c._on_frame

    def timed(rid: bytes, frame: bytes) -> None:
        log.append(("C.in", time.perf_counter()))
        on_frame(rid, frame)

    c._on_frame = timed  # type: ignore[method-assign]
    ready.send(True)
    import threading

    threading.Thread(target=lambda: (out.recv(), c.stop()), daemon=True).start()
    c.run()
    out.send(log)


def _timed_responder(addr: str, ready, out, direct: str = "") -> None:
    bus = ipc.Module("bench-responder", addr, context=zmq.Context())
    if direct:
        bus.offer_direct(direct)
    log: list = []
    done = []

    def answer(msg: Pose, env: ipc.Envelope) -> Pose:
        log.append(("R.handler", time.perf_counter()))
        if msg.robot == "stop":
            done.append(True)
        return msg

    bus.subscribe(Pose, answer)
    bus.listen(0.2)
    _stamp_sends(log, "R")
    _stamp_arrivals(bus, log, "R")
    _stamp_direct_arrivals(bus, log, "R")
    ready.send(True)
    bus.dispatch(until=lambda: bool(done))
    bus.listen(0.2)
    bus.close()
    out.send(log)


def query_timeline(n: int, direct: bool = False) -> list[tuple[str, str, float]]:
    """The median of each span of a query (see _TIMELINE, or _DIRECT_TIMELINE asked
    ``direct``), in us, over ``n`` queries whose stamps came in the expected order (a
    heartbeat or a sweep between them spoils one)."""
    where = tempfile.mkdtemp()
    addr = f"ipc://{where}/central.sock"
    timeline, stamps = (_DIRECT_TIMELINE, _DIRECT_STAMPS) if direct else (_TIMELINE, _STAMPS)
    c_end, c_far = mp.Pipe()
    central = mp.Process(target=_timed_central, args=(addr, c_far, c_far))
    central.start()
    c_end.recv()
    r_end, r_far = mp.Pipe()
    at = f"ipc://{where}/direct.sock" if direct else ""
    responder = mp.Process(target=_timed_responder, args=(addr, r_far, r_far, at))
    responder.start()
    r_end.recv()
    bus = ipc.Module("bench-asker", addr, context=zmq.Context())
    m = Pose(**_sample())
    for _ in range(100):
        bus.query(m, timeout=5.0, direct=direct)
    log: list = []
    sends = ipc.wire.send_to, ipc.wire.send
    _stamp_sends(log, "A")
    _stamp_arrivals(bus, log, "A")
    _stamp_direct_arrivals(bus, log, "A")
    for _ in range(n):
        log.append(("A.t0", time.perf_counter()))
        bus.query(m, timeout=5.0, direct=direct)
        log.append(("A.t1", time.perf_counter()))
    ipc.wire.send_to, ipc.wire.send = sends
    bus.query(Pose("stop", 0, 0, 0, 0), timeout=5.0)
    r_log = r_end.recv()
    responder.join()
    bus.close()
    c_end.send(True)
    c_log = c_end.recv()
    central.join()
    # Central's stamps are the heartbeats' alone when the queries go direct.
    events = sorted(log + r_log + ([] if direct else c_log), key=lambda e: e[1])
    spans: list[list[float]] = [[] for _ in timeline]
    i = 0
    while i < len(events):
        if events[i][0] != "A.t0":
            i += 1
            continue
        j = i
        while j < len(events) and events[j][0] != "A.t1":
            j += 1
        window = events[i : j + 1]
        if tuple(name for name, _ in window) == stamps:
            for k in range(len(timeline)):
                spans[k].append((window[k + 1][1] - window[k][1]) * 1e6)
        i = j + 1
    if not spans[0]:
        raise RuntimeError("no query's stamps came in the expected order")
    return [(label, kind, percentile(s, 0.5)) for (label, kind), s in zip(timeline, spans)]


def _print_timeline(n: int, direct: bool) -> tuple[list, float, float]:
    """Run and print :func:`query_timeline` (nothing for ``n`` 0); returns it, and its hops
    and our Python, summed (us)."""
    timeline = query_timeline(n, direct=direct) if n else []
    for label, kind, us in timeline:
        print(f"  {label:<36} {kind:<6} {us:6.1f} us")
    hops = sum(us for _, kind, us in timeline if kind == "hop")
    python = sum(us for _, kind, us in timeline if kind == "python")
    if timeline:
        what = "asked directly: the two hops" if direct else "the four hops"
        print(f"  {what} {hops:.1f} us, our Python {python:.1f} us (medians, summed)")
    return timeline, hops, python


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--queries", type=int, default=3_000)
    ap.add_argument("--rounds", type=int, default=3, help="best of N rounds for throughput")
    ap.add_argument("--rtt-rounds", type=int, default=3, help="best of N rounds for round trips")
    ap.add_argument(
        "--timeline", type=int, default=3_000, help="queries stamped for the timeline (0: none)"
    )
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
    raw, broker, ours, direct = [], [], [], []
    for r in range(args.rtt_rounds):
        raw += raw_rtt(args.queries)
        broker += raw_broker_rtt(args.queries)
        ours += bus_query_rtt(args.queries)
        direct += bus_query_rtt(args.queries, direct=True)
        print(
            f"round {r + 1}: raw round trip p50 {percentile(raw, 0.5):.0f} us; "
            f"through a bare broker {percentile(broker, 0.5):.0f} us; "
            f"bus query p50 {percentile(ours, 0.5):.0f} us, "
            f"asked directly {percentile(direct, 0.5):.0f} us (pooled so far)",
            flush=True,
        )
    raw_p50, bus_p50, bus_p99 = percentile(raw, 0.5), percentile(ours, 0.5), percentile(ours, 0.99)
    broker_p50, direct_p50 = percentile(broker, 0.5), percentile(direct, 0.5)
    print(
        f"raw round trip p50 {raw_p50:.0f} us; through a bare broker {broker_p50:.0f} us; "
        f"bus query p50 {bus_p50:.0f} us, p99 {bus_p99:.0f} us"
    )
    timeline, hops, python = _print_timeline(args.timeline, direct=False)
    direct_timeline, d_hops, d_python = _print_timeline(args.timeline, direct=True)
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
        "raw_rtt_us_p99": round(percentile(raw, 0.99), 1),
        "bus_query_rtt_us_p50": round(bus_p50, 1),
        "bus_query_rtt_us_p99": round(bus_p99, 1),
        "rtt_ratio_p50": round(bus_p50 / raw_p50, 3),
        # Four hops through three processes with nothing done at the broker, against the
        # same two-hop round trip: the floor of rtt_ratio_p50 on this machine (its two
        # cores run six busy threads here, against four in the raw round trip).
        "raw_broker_rtt_us_p50": round(broker_p50, 1),
        "raw_broker_rtt_ratio_p50": round(broker_p50 / raw_p50, 3),
        "rtt_over_raw_broker_p50": round(bus_p50 / broker_p50, 3),
        # The same query asked with direct=True (ipc/direct.py): two hops, as the raw
        # round trip's, central out of the path once it has given the route.
        "direct_query_rtt_us_p50": round(direct_p50, 1),
        "direct_query_rtt_us_p99": round(percentile(direct, 0.99), 1),
        "direct_rtt_ratio_p50": round(direct_p50 / raw_p50, 3),
        # Where a query's time goes (medians of each span, summed: query_timeline): the
        # four hops, and our Python in the three processes; the hops against the raw
        # round trip (the floor of that is raw_broker_rtt_ratio_p50, Python included).
        "query_hops_us_p50": round(hops, 1) if timeline else None,
        "query_python_us_p50": round(python, 1) if timeline else None,
        "query_hops_over_raw_rtt": round(hops / raw_p50, 3) if timeline else None,
        "direct_query_hops_us_p50": round(d_hops, 1) if direct_timeline else None,
        "direct_query_python_us_p50": round(d_python, 1) if direct_timeline else None,
        # Issue #16's targets: pub/sub at least 0.9 of raw, a query at most 2.3 round trips
        # (a query through central: the direct one is beside it, not instead of it).
        "targets_met": bool(bus_rate >= 0.9 * raw_rate and bus_p50 <= 2.3 * raw_p50),
        "direct_rtt_target_met": bool(direct_p50 <= 2.3 * raw_p50),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
