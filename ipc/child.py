"""What a child process of the system does before it runs (``preexec_fn``): die with its
parent, and run at another priority (or under the real-time policy) if asked."""

from __future__ import annotations

import argparse
import contextlib

# Imported here, not in the child: a preexec function runs in the forked child before
# exec, where an import may block on a lock another thread of the parent held at the fork
# (and, in a child that has dropped to another user, may not be allowed to read the file).
import ctypes
import os
import signal
import sys
from pathlib import Path

# The C library, opened in the parent for the same reason.
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def child_setup(nice: int = 0, fifo: int = 0) -> None:
    """In a child, before it runs: die with the parent (:func:`die_with_parent`); change its
    priority by ``nice``; with ``fifo`` (1 to 99), run it under the real-time policy
    SCHED_FIFO at that priority, its threads too (they inherit it), ahead of every
    ordinary process whenever it is ready.

    Any user may lower a priority (``nice`` > 0); only root, or a process with
    CAP_SYS_NICE, may raise it or choose SCHED_FIFO (and a container may forbid the
    latter even to root): where it is not permitted it is skipped, and the child runs
    as its parent does. The kernel keeps 5 % of each second for ordinary processes
    (``/proc/sys/kernel/sched_rt_runtime_us``), so a real-time child that spins cannot
    take the whole machine."""
    die_with_parent()
    if nice:
        with contextlib.suppress(PermissionError):
            os.nice(nice)
    if fifo:
        with contextlib.suppress(PermissionError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo))


def die_with_parent() -> None:
    """In a child, before it runs: on Linux, ask to be sent SIGTERM when the parent dies,
    even by SIGKILL (prctl PR_SET_PDEATHSIG), so that no child outlives it."""
    if _LIBC is None:  # not Linux
        return
    _LIBC.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # 1: PR_SET_PDEATHSIG


def _stat_field(pid: int | str, field: int) -> int | None:
    """Field ``field`` (numbered as proc(5) numbers them) of ``/proc/PID/stat``, or None
    where it cannot be read (no such process, no /proc)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command's name (field 2) may hold spaces and parentheses: count after its end.
    return int(stat[stat.rindex(")") + 2 :].split()[field - 3])


def cpu_seconds_of(pid: int) -> float | None:
    """The CPU time the process ``pid`` has used so far, user and system, in seconds
    (Linux's /proc), or None where it cannot be read (no such process, no /proc)."""
    user, system = _stat_field(pid, 14), _stat_field(pid, 15)
    if user is None or system is None:
        return None
    return (user + system) / os.sysconf("SC_CLK_TCK")


def nice_of(pid: int) -> int | None:
    """The nice value of the process ``pid`` (Linux's /proc), or None where it cannot be
    read (no such process, no /proc)."""
    return _stat_field(pid, 19)


def raise_to_fifo(pid: int, priority: int) -> bool:
    """Put every thread of the running process ``pid`` under SCHED_FIFO at ``priority`` (1
    to 99; the threads it starts later inherit it from the one that starts them).

    Returns:
        Whether it was done: False where it is not permitted (see :func:`child_setup`) or
        the process is gone.
    """
    try:
        threads = [int(t) for t in os.listdir(f"/proc/{pid}/task")]
    except OSError:
        return False
    done = False
    for tid in threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            done = True
        except PermissionError:
            return False
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
    return done


def fifo_of(pid: int) -> int | None:
    """The SCHED_FIFO priority of the process ``pid`` (0: it runs under another policy), or
    None where it cannot be read (no such process)."""
    try:
        if os.sched_getscheduler(pid) != os.SCHED_FIFO:
            return 0
        return os.sched_getparam(pid).sched_priority
    except OSError:
        return None


CPU_CHOICES = "auto, none or a CPU's index (0, 1, ...)"


def check_cpu_choice(text: str) -> str:
    """``text`` if it names where a process may run (:data:`CPU_CHOICES`: ``auto``, ``none``
    or the index of a CPU among those this process may use), else ValueError naming it."""
    if text in ("auto", "none") or (text.isdigit() and text.isascii()):
        return text
    raise ValueError(f"cpu: expected {CPU_CHOICES}, got {text!r}")


def cpu_choice_argument(text: str) -> str:
    """:func:`check_cpu_choice` as an argparse ``type``: the error names what is accepted."""
    try:
        return check_cpu_choice(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("cpu: ")) from None


def cpu_of(pid: int = 0) -> int | None:
    """The CPU that the process ``pid`` (0: this one) last ran on, or None where it cannot
    be read (no such process, no /proc)."""
    return _stat_field(pid or "self", 39)


def available_cpus() -> int:
    """How many CPUs this process may run on (its affinity; the machine's where unknown)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def run_on_one_cpu(index: int | None = None) -> int | None:
    """Keep this process on one CPU: the ``index``-th of those it may use (counted modulo
    their number), or with None the one it runs on now.

    It binds every thread the process has (an import may have started some: OpenBLAS's
    under numpy), and every thread started after inherits it. Why: a process
    whose threads hand the work along a chain (the one-process placement in lockstep, all
    of it under one GIL) gains nothing from a second core and pays for every hand-over to
    it, since waking a thread on an idle virtual CPU costs the hypervisor's wake-up; a
    lockstep run of the three-rib world took 26.5 s here bound to one CPU against 46.4 s
    free (docs/performance.md, "Issue #16, 2026-12-21 (fifth session)").

    Returns:
        The CPU, or None where a process cannot be bound (not Linux).
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if index is None:
        now = cpu_of()
        cpu = now if now in allowed else allowed[0]
    else:
        if index < 0:
            raise ValueError(f"cpu: a CPU's index is 0 or more, got {index}")
        cpu = allowed[index % len(allowed)]
    os.sched_setaffinity(0, {cpu})
    with contextlib.suppress(OSError):
        for tid in os.listdir("/proc/self/task"):
            with contextlib.suppress(OSError):  # one that ended meanwhile
                os.sched_setaffinity(int(tid), {cpu})
    return cpu
