"""An executive in its own process, serving tasks that others spawn on it: ``agent.py NAME``."""

from __future__ import annotations

import sys

import ipc
import tests.tdl.remote_tasks  # noqa: F401 - defines the tasks it serves
from tdl import Executive


def main() -> None:
    bus = ipc.Module(sys.argv[1])
    ex = Executive(bus, publish_events=True)
    print("ready", flush=True)
    try:
        ex.dispatch()
    finally:
        bus.close()


if __name__ == "__main__":
    main()
