"""Compiled (numba) real spherical harmonics: `basis.real_sh` in one pass, no temporaries.

`real_sh_kernel(order, directions)` evaluates exactly the recurrence of
`planners.sh.basis._sh_terms` (the same floating-point operations in the same order, with
the same constants computed in Python), point by point into one preallocated
``(n, (order+1)**2)`` array, so its values are bit-identical to the numpy path; for the
handful of points a planner step evaluates (the safety monitor's one position, the local
goal's one direction, the 45 quadrature nodes of an SH rotation) it avoids the numpy path's
per-term temporaries (about 0.2 ms a call). Frame: whatever frame ``directions`` are in.

Compiled at first use and cached by numba beside this file; `available()` says whether
numba imports (`basis.real_sh` falls back to numpy otherwise).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from planners.sh.lazy_kernel import LazyKernel

__all__ = ["available", "real_sh_kernel"]


def _build():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(u, order, q00, mm, k1, a, b, sqrt2, out):
        for i in range(u.shape[0]):
            x, y, z = u[i, 0], u[i, 1], u[i, 2]
            qmm = q00
            c, s = 1.0, 0.0
            for m in range(order + 1):
                if m > 0:
                    qmm = qmm * mm[m]
                    c, s = x * c - y * s, y * c + x * s
                q_prev2, q_prev = 0.0, qmm
                for l in range(m, order + 1):
                    if l == m:
                        q = qmm
                    elif l == m + 1:
                        q = z * q_prev * k1[m]
                    else:
                        q = z * q_prev * a[l, m] - q_prev2 * b[l, m]
                    if l > m:
                        q_prev2, q_prev = q_prev, q
                    if m == 0:
                        out[i, l * l + l] = q
                    else:
                        out[i, l * l + l + m] = q * c * sqrt2
                        out[i, l * l + l - m] = q * s * sqrt2
        return out

    return kernel


_KERNEL = LazyKernel(_build, "numba SH kernel")
available = _KERNEL.available


@functools.lru_cache(maxsize=16)
def _constants(order: int):
    """The recurrence's constants, computed exactly as `basis._sh_terms` computes them."""
    from planners.sh.basis import _a, _b, _mm_factor

    mm = np.ones(order + 1)
    k1 = np.zeros(order + 1)
    a = np.zeros((order + 1, order + 1))
    b = np.zeros((order + 1, order + 1))
    for m in range(order + 1):
        if m > 0:
            mm[m] = _mm_factor(m)
        k1[m] = math.sqrt(2.0 * m + 3.0)
        for l in range(m + 2, order + 1):
            a[l, m], b[l, m] = _a(l, m), _b(l, m)
    return 1.0 * (1.0 / math.sqrt(4.0 * math.pi)), mm, k1, a, b, math.sqrt(2.0)


def real_sh_kernel(order: int, directions: np.ndarray) -> np.ndarray:
    """``(n, (order+1)**2)`` real SH at ``directions (n, 3)`` (float64, C-contiguous),
    bit-identical to the numpy path of `basis.real_sh`; needs `available()`."""
    u = np.ascontiguousarray(directions, dtype=np.float64)
    out = np.empty((u.shape[0], (order + 1) ** 2))
    return _KERNEL(u, order, *_constants(order), out)
