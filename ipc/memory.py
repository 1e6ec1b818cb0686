"""Giving freed memory back to the system.

A process's allocator keeps what it freed for reuse: after a burst of connections
closes, central's resident size stays at its peak although the memory is free (libzmq
allocates each connection's buffers in its I/O thread's arena, which glibc does not trim
on its own). :func:`give_back` asks glibc to return it; elsewhere it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
from collections.abc import Callable


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        trim = ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):  # not glibc (musl, macOS)
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


def give_back() -> bool:
    """Return the process's free heap memory to the system, in every arena.

    Returns:
        Whether any was returned (False also where the allocator cannot be asked).
    """
    trim = _malloc_trim()
    return bool(trim is not None and trim(0))
