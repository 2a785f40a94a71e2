"""Hand freed heap memory back to the operating system (glibc's ``malloc_trim``).

Building and closing an env/planner pair (a PyBullet world, CasADi solvers, NumPy buffers)
frees hundreds of MB that glibc keeps in its heap, fragmented, rather than returning to the
OS. A process that rebuilds pairs often (the rollout cache evicting one per episode) then
holds about 1.4 GB of RSS that it is not using; trimming after each close keeps it at about
0.3 GB (``benchmarks/soak.py``). Elsewhere than glibc (macOS, musl) this does nothing.
"""

from __future__ import annotations

import gc

from planners.clib import libc

__all__ = ["release_free_heap"]


def release_free_heap() -> bool:
    """Collect reference cycles, then return the heap's free pages to the OS.

    Returns True if glibc's ``malloc_trim`` ran. Costs a full ``gc.collect()`` (tens of ms),
    so call it when something large was closed, not per step.
    """
    gc.collect()  # an env or planner in a reference cycle is only freed by the collector
    trim = getattr(libc(), "malloc_trim", None)  # glibc only
    if trim is None:
        return False
    trim(0)
    return True
