"""``syndicate replay run.mcap``: a recorded run played back, into the viewer or onto the bus.

The records are played in their order, paced by their simulated time
(``--speed`` times real time). Into the viewer (a window, or frames when
headless; space pauses the playback in a window), and, with ``--publish``,
republished on the bus as the same typed messages from a module named
``replay`` (published messages only: queries and answers were between their
modules), so that other tools can listen as if the run were live.
"""

from __future__ import annotations

import argparse
import threading
import time
from _thread import LockType
from pathlib import Path
from typing import Any

import ipc
import syndicate.launcher  # MESSAGE_MODULES: the message types to rebuild
from ipc.mcap import from_json, read_mcap
from syndicate.view.live import Display
from syndicate.view.render import _say_truncated, timed
from syndicate.view.scene import Scene


def play(
    recording: str | Path,
    speed: float = 1.0,
    scene: Scene | None = None,
    lock: LockType | None = None,
    bus: ipc.Module | None = None,
    paused: Any = None,
    on_step: Any = None,
    on_record: Any = None,
) -> dict[str, int]:
    """Play ``recording`` into ``scene`` and/or onto ``bus``; returns counts.

    ``paused()`` (if given) is polled: playback waits while it is true.
    ``on_step()`` is called between records, at most five times a second (a window's
    drawing); ``on_record()`` after every record (headless frames).
    """
    import importlib

    for name in syndicate.launcher.MESSAGE_MODULES.split(","):
        importlib.import_module(name)
    lock = lock or threading.Lock()
    records = timed(read_mcap(recording, on_truncated=_say_truncated))
    counts = {"records": len(records), "applied": 0, "published": 0, "unknown": 0}
    if not records:
        return counts
    t0, wall0 = records[0][0], time.monotonic()
    last_draw = 0.0
    for t, r in records:
        due = wall0 + (t - t0) / speed
        while True:
            if paused is not None and paused():
                pause_start = time.monotonic()
                while paused():
                    if on_step:
                        on_step()
                    time.sleep(0.05)
                wall0 += time.monotonic() - pause_start
                due = wall0 + (t - t0) / speed
            now = time.monotonic()
            if on_step and now - last_draw >= 0.2:
                on_step()
                last_draw = time.monotonic()
            left = due - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.05))
        if scene is not None:
            with lock:
                scene.apply(r.topic, r.data)
            counts["applied"] += 1
            if on_record:
                on_record()
        if bus is not None and r.data.get("_kind") == "pub":
            cls = ipc.lookup(r.topic)
            if cls is None:
                counts["unknown"] += 1
            else:
                bus.publish(from_json(cls, r.data))
                counts["published"] += 1
    return counts


def main(args: argparse.Namespace) -> int:
    if not Path(args.recording).exists():
        print(f"syndicate replay: no such file: {args.recording}")
        return 1
    if args.no_view and not args.publish:
        print("syndicate replay: --no-view without --publish would do nothing")
        return 2
    bus = ipc.Module("replay", args.central) if args.publish else None
    scene, lock = Scene(), threading.Lock()
    display = (
        None if args.no_view else Display(scene, lock, args.headless, Path(args.frames), every=5.0)
    )
    try:
        counts = play(
            args.recording,
            args.speed,
            scene=scene,
            lock=lock,
            bus=bus,
            paused=(lambda: display.paused) if display is not None else None,
            on_step=display.update if display is not None and not display.headless else None,
            on_record=display.update if display is not None and display.headless else None,
        )
        if display is not None and display.headless:
            final = display.save(Path(args.frames) / "final.png")
            print(f"replay: {len(display.written)} frames in {final.parent}")
    except ValueError as exc:
        print(f"syndicate replay: {exc}")
        return 1
    finally:
        if bus is not None:
            bus.close()
    print(f"replay: {counts}")
    return 0
