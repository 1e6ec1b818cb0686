"""The example worlds' runs, two at a time, each bound to a CPU of its own (a run of the
one-process placement keeps a core busy; this machine has two), in a thread of their own.

Started at the session's start, beside the other tests, the runs loaded the machine under
the realtime tests: a frozen controller's group stretched 6.0 mm where 5 is the limit
(tests/behaviors/test_faults.py). They run when their tests are reached, as before.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORLDS = ROOT / "examples" / "worlds"

# three-ribs is not run here: its ladder is every floor world's, its floor seven-ribs',
# and the planner's tests run it planned, in both placements (tests/planner/test_runs.py).
EXAMPLES = [
    "seven-ribs",
    "long-spars",
    "more-carriers",
    "mirrored",
    "corner",
    "lot-far-side",
    "pillars",
    "turned",
    "short-close",
    "narrow-link",
]
# The planning layer hands the steps down where a world has more than one rib-carrier
# (two serve the station in turn). Every run is of the one-process placement: each process
# reading the world it is given is shown by a user's tree on a world of its own across
# processes (tests/syndicate/test_run.py), in a fraction of the time.
PLANNED = {"more-carriers"}
EXPECTED_S = {  # each run's wall seconds alone, in a quiet hour
    "pillars": 90,
    "long-spars": 58,
    "more-carriers": 53,
    "seven-ribs": 50,
    "short-close": 45,
    "narrow-link": 30,
    "corner": 45,
    "lot-far-side": 25,
    "mirrored": 25,
    "turned": 25,
}


class WorldRuns:
    """Runs ``names`` (example worlds; ``planned``: with the planner) in the background."""

    def __init__(self, names: list[str], planned: set[str], expected: dict[str, float]):
        # The longest first, so that the last to start is a short one.
        self.pending = sorted(names, key=lambda n: -expected.get(n, 60))
        self.planned = planned
        self.tmp = Path(tempfile.mkdtemp(prefix="world-runs-"))
        self.at_once = 2
        self.running: dict[str, tuple[subprocess.Popen, int | None]] = {}
        self.done: dict[str, tuple[int, dict]] = {}
        self.stopped = False
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="world-runs", daemon=True)

    def start(self) -> WorldRuns:
        self._thread.start()
        return self

    def _launch(self, name: str) -> None:
        used = {cpu for _, cpu in self.running.values()}
        cpu = min({0, 1} - used, default=None)
        cmd = [
            sys.executable, "-m", "syndicate.cli", "demo", "--placement", "one",
            "--world", str(WORLDS / name), "--report", str(self.tmp / f"{name}.json"),
            "--cpu", "none" if cpu is None else str(cpu),
            *(["--planner"] if name in self.planned else []),
        ]  # fmt: skip
        p = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        self.running[name] = (p, cpu)

    def _reap(self) -> None:
        for name, (p, _) in list(self.running.items()):
            if p.poll() is None:
                continue
            err = p.stderr.read() if p.stderr else ""
            if p.stderr:
                p.stderr.close()
            print(name, p.returncode, err[-2000:])
            report = self.tmp / f"{name}.json"
            self.done[name] = (
                p.returncode,
                json.loads(report.read_text())
                if report.exists()
                else {"ok": False, "error": err[-500:]},
            )
            del self.running[name]

    def _loop(self) -> None:
        while True:
            with self._lock:
                if self.stopped or not (self.pending or self.running):
                    return
                self._reap()
                while self.pending and len(self.running) < self.at_once:
                    self._launch(self.pending.pop(0))
            time.sleep(0.2)

    def results(self, timeout: float) -> dict[str, tuple[int, dict]]:
        """Every run's exit code and report, once all have ended."""
        self._thread.join(timeout)
        if self._thread.is_alive():
            with self._lock:
                running = sorted(self.running)
            raise AssertionError(f"still running after {timeout} s: {running}")
        return self.done

    def stop(self) -> None:
        """Kill what still runs, and remove the reports' folder."""
        with self._lock:
            self.stopped = True
            for p, _ in self.running.values():
                if p.poll() is None:
                    p.kill()
                p.wait()
                if p.stderr:
                    p.stderr.close()
            self.running.clear()
        shutil.rmtree(self.tmp, ignore_errors=True)
