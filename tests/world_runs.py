"""The suite's long lockstep runs, two at a time, in a thread of their own: every example
world's run and the planning layer's runs (each a ``syndicate`` command that keeps one
core busy; this machine has two).

Run one after another, each left the other core idle: the planner's runs took 195 s of
wall time, the worlds' 266 s. Their tests are moved to the end of the session
(tests/conftest.py), and the pool starts when the first of them is reached, so that
nothing else runs beside it. (Started at the session's start, beside the other tests, the
runs loaded the machine under the realtime tests: a frozen controller's group stretched
6.0 mm where 5 is the limit, tests/behaviors/test_faults.py.)
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WORLDS = ROOT / "examples" / "worlds"

# three-ribs is not run here: its ladder is every floor world's, its floor seven-ribs',
# and the planner's tests run it planned, in two placements.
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
# (two serve the station in turn), and on pillars (its plan's durations are its own
# floor's: tests/planner/test_runs.py). Every run is of the one-process placement: each
# process reading the world it is given is shown by a user's tree on a world of its own
# across processes (tests/syndicate/test_run.py), in a fraction of the time.
PLANNED = {"more-carriers", "pillars"}
THREE_RIBS = str(WORLDS / "three-ribs")
TREE = ROOT / "tests" / "planner" / "trees" / "insert_rib.py"
BREAK_20 = ("--break", "spar-carrier-3@20")
BREAK_150 = ("--break", "rib-carrier-1@150")


@dataclass(frozen=True)
class Run:
    """One ``syndicate`` command: its arguments (a report is added), whether it takes a
    CPU of its own (``--cpu N``; a placement of several processes binds its own), and its
    wall seconds alone in a quiet hour (the longest start first)."""

    args: tuple[str, ...]
    expected_s: float
    binds: bool = True


def _world(name: str) -> tuple[str, ...]:
    planned = ("--planner",) if name in PLANNED else ()
    return ("demo", "--placement", "one", "--world", str(WORLDS / name), *planned)


RUNS: dict[str, Run] = {
    **{
        f"world:{name}": Run(_world(name), s)
        for name, s in {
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
        }.items()
    },
    # Two ladders of three-ribs, spar-carrier-3 breaking down at 20 s.
    "planner:breakdown": Run(
        ("demo", "--world", THREE_RIBS, "--ladders", "2", "--placement", "one", *BREAK_20),
        80,
    ),
    # three-ribs' only rib-carrier breaking down at 150 s.
    "planner:no-robot-left": Run(
        ("demo", "--world", THREE_RIBS, "--planner", "--placement", "one", *BREAK_150),
        18,
    ),
    "planner:minimal-command": Run(("run", str(TREE), "--placement", "one"), 30),
    # The default world's rib-catcher played by a differential-drive stand-in from the
    # first post attachment on (tests/syndicate/test_demo_hybrid.py).
    "hybrid:diff-drive": Run(
        (
            "demo",
            "--placement",
            "one",
            "--real",
            "rib-catcher-1=realbot-1@post attachment",
            "--real-kind",
            "diff-drive",
        ),
        105,
    ),
    # three-ribs planned, in one process and in a process a core.
    "planner:one": Run(("demo", "--world", THREE_RIBS, "--planner", "--placement", "one"), 35),
    "planner:cores": Run(
        ("demo", "--world", THREE_RIBS, "--planner", "--placement", "cores"), 40, binds=False
    ),
}


@dataclass(frozen=True)
class Result:
    """How a run ended: its exit code, its report (``{"ok": False, "error": ...}`` when it
    wrote none) and what it printed (stdout, then stderr)."""

    code: int
    report: dict
    out: str


class RunPool:
    """Runs :data:`RUNS` (or ``runs``) in the background, ``at_once`` at a time, each
    bound to a CPU of its own where it takes one."""

    def __init__(self, runs: dict[str, Run] | None = None, at_once: int = 2):
        self.runs = dict(RUNS if runs is None else runs)
        self.pending = sorted(self.runs, key=lambda n: -self.runs[n].expected_s)
        self.tmp = Path(tempfile.mkdtemp(prefix="suite-runs-"))
        self.at_once = at_once
        self.running: dict[str, tuple[subprocess.Popen, int | None]] = {}
        self.done: dict[str, Result] = {}
        self.stopped = False
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="suite-runs", daemon=True)

    def start(self) -> RunPool:
        self._thread.start()
        return self

    def _file(self, name: str, suffix: str) -> Path:
        return self.tmp / f"{name.replace(':', '-')}.{suffix}"

    def _launch(self, name: str) -> None:
        run = self.runs[name]
        used = {cpu for _, cpu in self.running.values()}
        cpu = min({0, 1} - used, default=None) if run.binds else None
        pin = ("--cpu", "none" if cpu is None else str(cpu)) if run.binds else ()
        cmd = [sys.executable, "-m", "syndicate.cli", *run.args, *pin]
        cmd += ["--report", str(self._file(name, "json"))]
        with self._file(name, "out").open("w") as out:
            p = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
        self.running[name] = (p, cpu)

    def _reap(self) -> None:
        for name, (p, _) in list(self.running.items()):
            if p.poll() is None:
                continue
            out = self._file(name, "out").read_text(errors="replace")
            report = self._file(name, "json")
            self.done[name] = Result(
                p.returncode,
                json.loads(report.read_text())
                if report.exists()
                else {"ok": False, "error": out[-500:]},
                out,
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

    def result(self, name: str, timeout: float = 1500) -> Result:
        """The run ``name``'s result, once it has ended (it fails the caller after
        ``timeout`` s)."""
        if name not in self.runs:
            raise KeyError(f"no run {name!r} in the pool ({', '.join(sorted(self.runs))})")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if name in self.done:
                    result = self.done[name]
                    print(result.out[-4000:])
                    return result
                if self.stopped or not self._thread.is_alive():
                    break
            time.sleep(0.2)
        with self._lock:
            running = sorted(self.running)
        raise AssertionError(f"{name}: not ended after {timeout} s (running: {running})")

    def stop(self) -> None:
        """Kill what still runs, and remove the reports' folder."""
        with self._lock:
            self.stopped = True
            for p, _ in self.running.values():
                if p.poll() is None:
                    p.kill()
                p.wait()
            self.running.clear()
        shutil.rmtree(self.tmp, ignore_errors=True)
