"""The process's C library through ctypes, for the few calls Python does not expose.

Used to flush C's stdout buffers (`planners.mpc.solvers`) and to trim the heap
(`evaluation.heap`). None where no C library can be found or loaded.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["libc"]


@functools.cache
def libc() -> ctypes.CDLL | None:
    """The C library (loaded once), or None."""
    name = ctypes.util.find_library("c")
    try:
        return ctypes.CDLL(name) if name else None
    except OSError:
        return None
