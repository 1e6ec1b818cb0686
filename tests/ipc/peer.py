"""A bus module in its own process, for the multi-process tests.

Roles:
    echo NAME          answer Ping queries with Pong(n * 2, by=NAME); publish Pong for Ping
    relay NAME         on Hop publish Done (the second link of a chain)
    sink NAME          handle Done; count them
    slow NAME SECONDS  answer Ping after sleeping SECONDS (a module that is late)
    late NAME          wait for a Ping query, answer it after 0.3 s of timers (a delayed response)
    idle NAME          connect and do nothing but listen
    hold NAME          subscribe to Hop but do not listen until stdin says 'go'
    chatty NAME N      answer a Ping query, then publish Pong(0..N-1) right behind the reply

With ``PEER_DIRECT`` set (to an address, or to ``1`` for the default), the module also
answers queries directly (``Module.offer_direct``) and prints its endpoint before "ready".
"""

from __future__ import annotations

import os
import sys
import time

import ipc
from tests.ipc.msgs import Done, Hop, Ping, Pong


def main() -> None:
    role, name = sys.argv[1], sys.argv[2]
    bus = ipc.Module(name)
    if role == "echo":

        def on_ping(msg: Ping, env: ipc.Envelope) -> Pong | None:
            if env.is_query:
                return Pong(msg.n * 2, by=name)
            bus.publish(Pong(msg.n, by=name))
            return None

        bus.subscribe(Ping, on_ping)
    elif role == "relay":
        bus.subscribe(Hop, lambda m, e: bus.publish(Done(m.n)))
    elif role == "sink":
        bus.subscribe(Done, lambda m, e: None)
    elif role == "slow":
        delay = float(sys.argv[3])

        def on_slow(msg: Ping, env: ipc.Envelope) -> Pong:
            time.sleep(delay)
            return Pong(msg.n, by=name)

        bus.subscribe(Ping, on_slow)
    elif role == "late":

        def on_late(msg: Ping, env: ipc.Envelope) -> None:
            bus.call_later(0.3, lambda t, now: bus.respond(env, Pong(msg.n, by=name)))

        bus.subscribe(Ping, on_late)
    elif role == "chatty":
        count = int(sys.argv[3])

        def on_chatty(msg: Ping, env: ipc.Envelope) -> None:
            bus.respond(env, Pong(msg.n, by=name))
            for i in range(count):
                bus.publish(Pong(i, by=name))

        bus.subscribe(Ping, on_chatty)
    elif role == "hold":
        bus.subscribe(Hop, lambda m, e: bus.publish(Done(m.n)))
        print("subscribed", flush=True)
        sys.stdin.readline()
    direct = os.environ.get("PEER_DIRECT")
    if direct:
        print("direct at", bus.offer_direct() if direct == "1" else bus.offer_direct(direct))
    print("ready", flush=True)
    try:
        bus.dispatch()
    finally:
        bus.close()


if __name__ == "__main__":
    main()
