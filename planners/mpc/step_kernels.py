"""Compiled (numba) loops of the local goal: the rays' exit distance from the flight box and
the candidate search, bit-identical to their numpy forms, without per-call temporaries.

`box_exit_distance` (`planners.mpc.constraints`) and the candidate search of `local_goal`
(`planners.mpc.local_goal`) run once per step over every lidar ray (about a thousand);
their numpy forms build a handful of (n, 3) temporaries each (about 0.1 ms a step). The
kernels here compute the same floating-point expressions in the same order, element by
element: the exit distance ``t_i = min_k t_ik`` with ``t_ik = (hi_k - p_k) / u_ik`` for
``u_ik > 0``, ``(lo_k - p_k) / u_ik`` for ``u_ik < 0``, else inf, then ``max(t_i, 0)``
(a NaN anywhere in a row gives NaN, as ``ndarray.min`` does); the candidate search
``argmin_i sum_k (s f_i u_ik - rel_k)^2`` summed k = 0, 1, 2 in that order (numpy's order
for three terms), the first index on ties, the first NaN if there is one (``np.argmin``).

Frames: whatever frame the caller's positions and directions share (world here); metres.
`_COMPILED = False` (a benchmark's "old" path) or numba missing: the callers keep numpy.
"""

from __future__ import annotations

import numpy as np

from sh_gym.lazy_kernel import LazyKernel

__all__ = ["available", "box_exit_kernel", "nearest_candidate_kernel"]

_COMPILED = True


def _build():
    import numba

    @numba.njit(cache=True, nogil=True)
    def box_exit(p, u, lo, hi):
        n = u.shape[0]
        out = np.empty(n)
        for i in range(n):
            best = np.inf
            for k in range(3):
                uk = u[i, k]
                if uk > 0:
                    t = (hi[k] - p[k]) / uk
                elif uk < 0:
                    t = (lo[k] - p[k]) / uk
                else:
                    t = np.inf
                if np.isnan(t) or np.isnan(best):
                    best = np.nan
                elif t < best:
                    best = t
            out[i] = best if (np.isnan(best) or best > 0.0) else 0.0
        return out

    @numba.njit(cache=True, nogil=True)
    def nearest(u, f, scale, rel):
        best, best_i = np.inf, 0
        for i in range(u.shape[0]):
            sf = scale * f[i]
            d0 = sf * u[i, 0] - rel[0]
            d1 = sf * u[i, 1] - rel[1]
            d2 = sf * u[i, 2] - rel[2]
            s = d0 * d0 + d1 * d1 + d2 * d2
            if np.isnan(s):
                return i
            if s < best:
                best, best_i = s, i
        return best_i

    return box_exit, nearest


_KERNELS = LazyKernel(_build, "numba local-goal kernels")


def available() -> bool:
    """True when the kernels may be used (`_COMPILED` and numba builds them)."""
    return _COMPILED and _KERNELS.available()


def box_exit_kernel(position: np.ndarray, directions: np.ndarray, lo, hi) -> np.ndarray:
    """Exit distance (m) of each unit direction (n, 3) from `position` (3,) out of the box
    [lo, hi] (m); as `constraints.box_exit_distance`. Needs `available()`."""
    box_exit, _ = _KERNELS._kernel
    return box_exit(
        np.ascontiguousarray(position, dtype=np.float64).reshape(3),
        np.ascontiguousarray(directions, dtype=np.float64),
        np.ascontiguousarray(lo, dtype=np.float64).reshape(3),
        np.ascontiguousarray(hi, dtype=np.float64).reshape(3),
    )


def nearest_candidate_kernel(
    directions: np.ndarray, free: np.ndarray, scale: float, rel: np.ndarray
) -> int:
    """Index of the ray whose candidate ``scale * free_i * u_i`` (m) lies nearest `rel` (3,)
    (m); as `local_goal`'s numpy search. Needs `available()`."""
    _, nearest = _KERNELS._kernel
    return int(
        nearest(
            np.ascontiguousarray(directions, dtype=np.float64),
            np.ascontiguousarray(free, dtype=np.float64),
            float(scale),
            np.ascontiguousarray(rel, dtype=np.float64).reshape(3),
        )
    )
