"""Greedy spacing of random candidates (Forest, Clutter): which ones a scenario keeps.

`sequential_accept(centres, radii, gap, n_max)` walks the candidates in order and keeps
each one whose bounding ball is at least `gap` (m) from every ball kept before it, until
`n_max` are kept. Centres (m, d) in m (world frame; d = 2 for Forest's x-y, 3 for
Clutter), radii (m,) in m.

The compiled kernel (numba, built at first use and cached on disk, `sh_gym.lazy_kernel`)
computes the same floating-point expressions in the same order as the numpy reference
`sequential_accept_numpy` (per kept ball: the squared differences summed over the axes
in order from 0.0, `sqrt`, minus the kept radius, minus the candidate's radius, compared
with `gap`), so both keep the same candidates for finite input. The reference stays as
the path where numba is unavailable and as the kernel's test oracle.
"""

from __future__ import annotations

import math

import numpy as np

from sh_gym.lazy_kernel import LazyKernel

__all__ = ["sequential_accept", "sequential_accept_numpy"]


def sequential_accept_numpy(
    cands: np.ndarray, radii: np.ndarray, gap: float, n_max: int
) -> list[int]:
    """Indices of candidates (centres, bounding radii) kept greedily `gap` apart (numpy)."""
    keep: list[int] = []
    for i in range(len(cands)):
        if len(keep) >= n_max:
            break
        if keep:
            k = np.asarray(keep)
            d = np.linalg.norm(cands[k] - cands[i], axis=1) - radii[k] - radii[i]
            if d.min() < gap:
                continue
        keep.append(i)
    return keep


def _build():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(cands, radii, gap, n_max):
        m, dim = cands.shape
        keep = np.empty(max(min(m, n_max), 0), dtype=np.int64)
        nk = 0
        for i in range(m):
            if nk >= n_max:
                break
            ok = True
            for j in range(nk):
                k = keep[j]
                s = 0.0
                for a in range(dim):
                    diff = cands[k, a] - cands[i, a]
                    s += diff * diff
                if math.sqrt(s) - radii[k] - radii[i] < gap:
                    ok = False
                    break
            if ok:
                keep[nk] = i
                nk += 1
        return keep[:nk]

    return kernel


_KERNEL = LazyKernel(_build, "numba candidate-spacing kernel")


def sequential_accept(cands: np.ndarray, radii: np.ndarray, gap: float, n_max: int) -> np.ndarray:
    """Indices (k,) int64 of the candidates kept, in order (see the module docstring)."""
    c = np.ascontiguousarray(cands, dtype=np.float64)
    r = np.ascontiguousarray(radii, dtype=np.float64)
    if c.ndim != 2 or r.shape != (len(c),):
        raise ValueError(f"cands must be (m, d) and radii (m,), got {c.shape} and {r.shape}")
    if _KERNEL.available():
        return _KERNEL(c, r, float(gap), int(n_max))
    return np.asarray(sequential_accept_numpy(c, r, gap, n_max), dtype=np.int64)
