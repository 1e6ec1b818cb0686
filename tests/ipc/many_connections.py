"""Many connections to central from one process, for the tests and benchmarks of what
they cost it: ``python -m tests.ipc.many_connections ADDRESS COUNT [--names PREFIX]``.

Opens ``COUNT`` connections (each saying hello as ``PREFIX-i`` with ``--names``), prints
``open N`` once central has welcomed every named one (or at once, unnamed), then waits
for a line on stdin, counts the connect and disconnect notices its connections were
sent, closes them all and prints ``closed notices K``.
"""

from __future__ import annotations

import argparse
import sys
import time

import msgpack
import zmq

from ipc import protocol as P


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("address")
    ap.add_argument("count", type=int)
    ap.add_argument("--names", default="")
    args = ap.parse_args()
    ctx = zmq.Context()
    socks = []
    for i in range(args.count):
        sock = ctx.socket(zmq.DEALER)
        sock.setsockopt(zmq.LINGER, 0)
        ident = P.new_identity()
        sock.setsockopt(zmq.ROUTING_ID, ident)
        sock.connect(args.address)
        if args.names:
            sock.send(P.HELLO + ident + msgpack.packb([f"{args.names}-{i}", {}]))
        socks.append(sock)
    welcomed = 0
    deadline = time.monotonic() + 60
    waiting = list(socks) if args.names else []
    while waiting and time.monotonic() < deadline:
        still = []
        for sock in waiting:
            took = False
            while sock.poll(0):  # everything waiting is read: central also probes
                took = sock.recv()[P.IDENT_LEN : P.PREFIX] == P.WELCOME or took
            if took:
                welcomed += 1
            else:
                still.append(sock)
        waiting = still
        time.sleep(0.05)
    print(f"open {len(socks)} welcomed {welcomed}", flush=True)
    sys.stdin.readline()
    notices = 0
    for sock in socks:
        while sock.poll(0):
            frames = [sock.recv()]
            if frames[0][P.IDENT_LEN : P.PREFIX] == P.BATCH:
                frames = P.batched_frames(frames[0][P.PREFIX :])
            notices += sum(f[P.IDENT_LEN : P.PREFIX] in (P.CONNECT, P.DISCONNECT) for f in frames)
        sock.close(0)
    ctx.term()
    print(f"closed notices {notices}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
