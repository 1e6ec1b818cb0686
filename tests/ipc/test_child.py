"""What a child process does before it runs (``ipc.child``): its priority, raised where
permitted and left alone where not. (Its death with its parent is tested with the
launcher's children: tests/syndicate/test_demo.py.)"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import pytest

from ipc.child import check_cpu_choice, child_setup, fifo_of, nice_of, raise_to_fifo, run_on_one_cpu
from tests.conftest import fifo_permitted, nice_raise_permitted

# A program any user may run (the child may drop to another user before it execs).
SLEEPER = [shutil.which("sleep") or "/bin/sleep", "30"]


def _start(setup) -> subprocess.Popen:
    return subprocess.Popen(SLEEPER, preexec_fn=setup, stdin=subprocess.DEVNULL)


def _stop(p: subprocess.Popen) -> None:
    p.kill()
    p.wait(5)


@pytest.mark.timeout(30)
def test_a_child_runs_lower_or_higher_by_its_nice() -> None:
    here = nice_of(os.getpid())
    assert here is not None
    lower = _start(lambda: child_setup(7))
    try:
        assert nice_of(lower.pid) == here + 7
    finally:
        _stop(lower)
    if not nice_raise_permitted():
        pytest.skip("raising a priority needs root or CAP_SYS_NICE here")
    higher = _start(lambda: child_setup(-3))
    try:
        assert nice_of(higher.pid) == here - 3
    finally:
        _stop(higher)


@pytest.mark.timeout(30)
def test_a_raise_that_is_not_permitted_leaves_the_child_at_its_parents_priority() -> None:
    if os.geteuid() != 0:
        pytest.skip("needs root to become another user in the child")
    here = nice_of(os.getpid())

    def as_nobody() -> None:
        os.setgid(65534)
        os.setuid(65534)  # no CAP_SYS_NICE any more
        child_setup(-5)

    p = _start(as_nobody)
    try:
        time.sleep(0.3)
        assert p.poll() is None, "the child did not run"
        assert nice_of(p.pid) == here
    finally:
        _stop(p)


def test_no_such_process_has_no_nice() -> None:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait(10)
    assert nice_of(p.pid) is None


@pytest.mark.timeout(30)
def test_a_child_runs_under_sched_fifo_where_permitted_and_as_its_parent_where_not() -> None:
    p = _start(lambda: child_setup(0, 7))
    try:
        time.sleep(0.2)
        assert p.poll() is None, "the child did not run"
        assert fifo_of(p.pid) == (7 if fifo_permitted() else 0)
        assert nice_of(p.pid) == nice_of(os.getpid())
    finally:
        _stop(p)
    assert fifo_of(os.getpid()) == 0  # the parent is left as it was
    if os.geteuid() != 0:
        return

    def as_nobody() -> None:
        os.setgid(65534)
        os.setuid(65534)
        child_setup(0, 7)

    q = _start(as_nobody)
    try:
        time.sleep(0.2)
        assert q.poll() is None, "the child did not run"
        assert fifo_of(q.pid) == 0
    finally:
        _stop(q)


@pytest.mark.timeout(30)
def test_a_running_process_is_raised_to_sched_fifo_with_every_thread() -> None:
    code = "import threading, time; threading.Thread(target=time.sleep, args=(30,)).start(); "
    code += "print(flush=True); time.sleep(30)"
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        p.stdout.readline()  # its second thread is running
        threads = [int(t) for t in os.listdir(f"/proc/{p.pid}/task")]
        assert len(threads) == 2
        permitted = fifo_permitted()
        assert raise_to_fifo(p.pid, 6) == permitted
        assert [fifo_of(t) for t in threads] == [6 if permitted else 0] * 2
    finally:
        _stop(p)
    assert raise_to_fifo(p.pid, 6) is False  # gone


BOUND = """
import os, sys, threading, time, zmq
from pathlib import Path
from ipc.child import run_on_one_cpu
early = threading.Thread(target=time.sleep, args=(1.0,))  # started before the binding
early.start()
cpu = run_on_one_cpu(int(sys.argv[1]) if sys.argv[1] != "here" else None)
ctx = zmq.Context(io_threads=2)
sock = ctx.socket(zmq.PAIR)
sock.bind("inproc://x")
time.sleep(0.2)
lists = sorted(
    (t / "status").read_text().split("Cpus_allowed_list:")[1].split()[0]
    for t in Path("/proc/self/task").iterdir()
)
print(cpu, len(lists), *set(lists))
"""


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="one CPU: nothing to choose")
def test_a_process_bound_to_one_cpu_has_every_thread_there_zeromqs_too() -> None:
    allowed = sorted(os.sched_getaffinity(0))
    for arg, want in (("1", allowed[1]), (str(len(allowed)), allowed[0]), ("here", None)):
        p = subprocess.run([sys.executable, "-c", BOUND, arg], capture_output=True, text=True)
        cpu, threads, *lists = p.stdout.split()
        # The main thread, the early one, ZeroMQ's two I/O threads and its reaper.
        assert threads == "5"
        assert lists == [cpu], (arg, p.stdout, p.stderr)
        assert want is None or int(cpu) == want
    with pytest.raises(ValueError, match="a CPU's index is 0 or more"):
        run_on_one_cpu(-1)


def test_where_a_process_may_run_is_checked_naming_what_is_accepted() -> None:
    assert [check_cpu_choice(t) for t in ("auto", "none", "0", "3")] == ["auto", "none", "0", "3"]
    for bad in ("", "-1", "1.5", "all", "\u00b2"):
        with pytest.raises(ValueError, match="expected auto, none or a CPU's index"):
            check_cpu_choice(bad)
