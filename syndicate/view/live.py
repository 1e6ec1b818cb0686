"""``python -m syndicate.view.live``: the live viewer, a process of its own on the bus.

``syndicate demo --view`` starts it (any placement, any clock mode); the run
waits until it is connected. It subscribes to what the scene needs (the
simulator's layout, poses, world changes and collisions, the assembly's
progress and report, the executives' task events) on a bus thread, and draws:

- in a window when there is a display (``$DISPLAY`` and an interactive
  matplotlib backend), on the main thread: about five frames a second; space
  pauses the drawing;
- headless otherwise (or with ``--headless``), on the bus thread: a PNG frame
  every ``--every`` simulated seconds into ``--frames`` (default
  ``syndicate-view/``; in lockstep the run waits for each), and ``final.png``
  at the end.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import ipc
from ipc.mcap import to_json
from simulator import messages as S
from simulator.messages import answer_ready
from syndicate.messages import Progress, Report
from syndicate.view.scene import Scene
from tdl.messages import NodeEvent

TOPICS: tuple[type, ...] = (
    S.Layout,
    S.Poses,
    S.WorldChanged,
    S.CollisionEvent,
    Progress,
    Report,
    NodeEvent,
)


def has_display() -> bool:
    """Whether a window can be opened here (a display, and an interactive backend)."""
    if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        return False
    try:
        import matplotlib

        return matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo")
    except Exception:
        return False


class Display:
    """Draws a scene shared with a feeding thread (under ``lock``): a window or files."""

    def __init__(
        self, scene: Scene, lock: threading.Lock, headless: bool, frames: Path, every: float
    ) -> None:
        self.scene, self.lock = scene, lock
        self.headless = headless or not has_display()
        self.frames, self.every = frames, every
        self.factory = None  # the regions come with the run (syn.Floor)
        self.paused = False
        self.written: list[Path] = []
        self._next = 0.0
        if self.headless:
            import matplotlib

            matplotlib.use("Agg")
            from syndicate.view.draw import new_figure

            self.fig, self.floor, self.panel = new_figure()
            self.frames.mkdir(parents=True, exist_ok=True)
        else:
            import matplotlib.pyplot as plt

            self.fig = plt.figure(figsize=(14, 7))
            self.floor = self.fig.add_axes((0.04, 0.06, 0.64, 0.88))
            self.panel = self.fig.add_axes((0.70, 0.06, 0.29, 0.88))
            self.fig.canvas.mpl_connect("key_press_event", self._key)
            plt.ion()
            plt.show(block=False)

    def _key(self, event: Any) -> None:
        if event.key == " ":
            self.paused = not self.paused

    def _draw(self, title: str = "") -> None:
        from syndicate.view.draw import draw

        with self.lock:
            draw(self.fig, self.floor, self.panel, self.scene, self.factory, title=title)

    def update(self) -> None:
        """Draw if it is time (a window: now; files: every ``every`` simulated seconds)."""
        if self.headless:
            if self.scene.robots and self.scene.time >= self._next:
                self._next = self.scene.time + self.every
                self.save(self.frames / f"frame-{len(self.written):04d}.png")
            return
        import matplotlib.pyplot as plt

        if not self.paused:
            self._draw()
            self.fig.canvas.draw_idle()
        plt.pause(0.2)

    def save(self, path: Path) -> Path:
        self._draw()
        self.fig.savefig(path)
        self.written.append(path)
        return path

    @property
    def open(self) -> bool:
        if self.headless:
            return True
        import matplotlib.pyplot as plt

        return plt.fignum_exists(self.fig.number)


def feed(
    bus: ipc.Module,
    scene: Scene,
    lock: threading.Lock,
    after: Callable[[], None] | None = None,
) -> None:
    """Subscribe ``scene`` to what it needs on ``bus`` (handlers run on the bus's thread);
    ``after`` is called once each message is applied, on that thread."""

    def handler(name: str) -> Callable[[Any, ipc.Envelope], None]:
        def on(msg: Any, env: ipc.Envelope) -> None:
            data = to_json(msg)
            with lock:
                scene.apply(name, data)
            if after is not None:
                after()

        return on

    for cls in TOPICS:
        name = ipc.spec_of(cls).name
        bus.subscribe(cls, handler(name), queue_length=1 if cls is S.Poses else None)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="syndicate.view.live", description=__doc__)
    ap.add_argument("--headless", action="store_true", help="write frames, open no window")
    ap.add_argument("--frames", default="syndicate-view", help="folder for headless frames")
    ap.add_argument(
        "--every", type=float, default=5.0, help="simulated seconds between headless frames"
    )
    ap.add_argument("--central", default=None)
    args = ap.parse_args(argv)
    if args.every <= 0:
        ap.error(f"--every must be > 0, got {args.every}")
    scene, lock = Scene(), threading.Lock()
    bus = ipc.Module("viewer", args.central)
    display = Display(scene, lock, args.headless, Path(args.frames), args.every)
    # Headless frames are drawn by the bus's handlers, when the scene reaches a frame's
    # simulated time: in lockstep the step waits for the drawing (the viewer is not idle
    # until its handler returns), so a frame is written every ``--every`` simulated
    # seconds however fast the run goes. A window is drawn by the main loop, at its pace.
    feed(bus, scene, lock, after=display.update if display.headless else None)
    stop = threading.Event()

    def serve() -> None:
        while not stop.is_set():
            bus.listen(0.05)

    answer_ready(bus)
    thread = threading.Thread(target=serve, name="viewer-bus", daemon=True)
    thread.start()
    mode = (
        "headless, frames in " + str(Path(args.frames).resolve()) if display.headless else "window"
    )
    print(f"viewer: {mode}", flush=True)

    quit_ = threading.Event()  # SIGTERM: finish the last frame, then go
    signal.signal(signal.SIGTERM, lambda signum, frame: quit_.set())
    try:
        while display.open and scene.report is None and not quit_.is_set():
            if display.headless:
                time.sleep(0.1)
            else:
                display.update()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        stop.set()
        thread.join(timeout=2)
        if display.headless:
            final = display.save(Path(args.frames) / "final.png")
            print(f"viewer: {len(display.written)} frames; last {final}", flush=True)
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
