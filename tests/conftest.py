"""Fixtures shared by every suite: central brokers and child processes, always cleaned up."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("ipc", "tdl", "behaviors", "simulator", "syndicate", "examples", "benchmarks", "tests")


def _compile_packages() -> None:
    """Write the project's bytecode once, before any test starts a process.

    The suite starts hundreds of Python processes. Where ``PYTHONDONTWRITEBYTECODE`` is
    set (as on this project's machines and in CI) none of them writes a ``.pyc``, so each
    one compiled every module of ours it imports from source again: a quarter of a
    second per process here, half of what a robot's process takes to start. Bytecode
    already written is still read under that setting."""
    import compileall

    for pkg in PACKAGES:
        try:
            compileall.compile_dir(ROOT / pkg, quiet=2)
        except OSError:  # a checkout we may not write to: the processes compile as before
            return


_compile_packages()


class Processes:
    """Starts child processes and guarantees they are gone at teardown (terminate, then kill)."""

    def __init__(self) -> None:
        self.children: list[subprocess.Popen] = []

    def start(
        self, *args: str, env: dict[str, str] | None = None, prefix: tuple[str, ...] = ()
    ) -> subprocess.Popen:
        """Python with ``args``, after ``prefix`` if given (``ip netns exec NS``: it execs
        Python in its place, so the child is still the one stopped at teardown)."""
        full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
        proc = subprocess.Popen(
            [*prefix, sys.executable, *args],
            env=full_env,
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.children.append(proc)
        return proc

    def stop_all(self) -> None:
        for p in self.children:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 5
        for p in self.children:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            for stream in (p.stdin, p.stdout, p.stderr):
                if stream:
                    stream.close()


@pytest.fixture
def procs() -> Iterator[Processes]:
    p = Processes()
    try:
        yield p
    finally:
        p.stop_all()


@pytest.fixture
def sock_dir() -> Iterator[Path]:
    # Unix socket paths are limited to ~100 bytes: pytest's tmp_path can be longer.
    d = Path("/tmp") / f"syn-{uuid.uuid4().hex[:10]}"
    d.mkdir()
    try:
        yield d
    finally:
        for f in d.iterdir():
            f.unlink()
        d.rmdir()


@pytest.fixture
def central_proc(procs: Processes, sock_dir: Path) -> str:
    """Central in its own process, on a Unix socket; returns its address."""
    address = f"ipc://{sock_dir}/central"
    proc = procs.start("-m", "ipc.central", "--address", address)
    line = proc.stdout.readline()
    assert line.startswith("central: listening at"), (line, proc.stderr.read())
    return address


@pytest.fixture
def central_thread(sock_dir: Path) -> Iterator[tuple[object, str]]:
    """Central in a thread of this process (its counters are inspectable), on a Unix socket."""
    import ipc

    address = f"ipc://{sock_dir}/central"
    central = ipc.Central(address).start()
    try:
        yield central, address
    finally:
        central.stop()


def wait_until(
    cond: Callable[[], bool], timeout: float = 5.0, step: Callable[[], object] | None = None
) -> bool:
    """Poll ``cond`` (running ``step`` between polls) until true or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        if step is not None:
            step()
        else:
            time.sleep(0.01)
    return cond()


def fifo_permitted() -> bool:
    """Whether this machine lets a child of ours choose SCHED_FIFO (root or CAP_SYS_NICE,
    and a container that allows real-time scheduling)."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return (
        subprocess.run([sys.executable, "-c", probe], capture_output=True, timeout=30).returncode
        == 0
    )


def nice_raise_permitted() -> bool:
    """Whether this process may raise a child's priority (root, or CAP_SYS_NICE)."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0) - 1)
    except PermissionError:
        return False
    os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0) + 1)
    return True


@pytest.fixture(scope="session")
def suite_runs() -> Iterator[object]:
    """The suite's long lockstep runs (tests/world_runs.py), two at a time from the first
    test that asks for one; every process killed at the end, whatever happened."""
    from tests.world_runs import RunPool

    pool = RunPool().start()
    try:
        yield pool
    finally:
        pool.stop()


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests of the shared long runs last, in their files' order: the runs then start
    when the first of them is reached, and no other test runs beside them."""
    pooled = [i for i in items if "suite_runs" in getattr(i, "fixturenames", ())]
    if pooled:
        ids = {id(i) for i in pooled}
        items[:] = [i for i in items if id(i) not in ids] + pooled
