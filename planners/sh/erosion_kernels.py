"""Compiled (numba) geometric erosion over a prepared `NeighbourTable`: one pass, no temporaries.

`table_erode` computes exactly what `NeighbourTable.erode` computes with numpy (the same
pairs, the same floating-point expressions in the same order): per hit ``j`` within reach,
the angle-sorted prefix of its table neighbours inside ``asin(r / |p_j|)`` (the ray enters
the ball ``|x - p_j| <= r`` at ``t = u.p - sqrt(max(r^2 - |p|^2 + (u.p)^2, 0))``), and
hits with a wider cone (closer than ``r / sin(alpha_max)``) densely against every query
direction (`preprocess._erode_dense`'s rule: the ray must meet the ball and the ball lie in
front of it, or contain the origin). Frame: the pattern's own (sensor) frame; metres.

Compiled at first use and cached by numba beside this file (``__pycache__``, or
``NUMBA_CACHE_DIR``); `available()` says whether numba imports.
"""

from __future__ import annotations

import math

import numpy as np

from planners.sh.lazy_kernel import LazyKernel

__all__ = ["available", "table_erode"]


def _build():
    import numba

    @numba.njit(cache=True, nogil=True)
    def kernel(key, start, query_of, cos, obstacle_dirs, query_dirs, ranges, r, cap, alpha_max):
        m = query_dirs.shape[0]
        out = np.full(m, cap)
        r2 = r * r
        for j in range(ranges.shape[0]):
            pr = ranges[j]
            if not pr < cap + r:
                continue
            if pr > r:
                s = r / pr
                if s > 1.0:
                    s = 1.0
                alpha = math.asin(s)
            else:
                alpha = math.pi
            if alpha > alpha_max:
                # Wide cone: every query direction (as preprocess._erode_dense).
                px = obstacle_dirs[j, 0] * pr
                py = obstacle_dirs[j, 1] * pr
                pz = obstacle_dirs[j, 2] * pr
                p2 = px * px + py * py + pz * pz
                inside = p2 <= r2
                for i in range(m):
                    along = query_dirs[i, 0] * px + query_dirs[i, 1] * py + query_dirs[i, 2] * pz
                    disc = r2 - p2 + along * along
                    if disc >= 0.0 and (along > 0.0 or inside):
                        t = along - math.sqrt(disc)
                        if t < out[i]:
                            out[i] = t
                continue
            limit = j * 4.0 + alpha
            for k in range(start[j], start[j + 1]):
                if key[k] > limit:
                    break
                along = cos[k] * pr
                disc = r2 - pr * pr + along * along
                if disc < 0.0:
                    disc = 0.0
                t = along - math.sqrt(disc)
                q = query_of[k]
                if t < out[q]:
                    out[q] = t
        return out

    return kernel


_KERNEL = LazyKernel(_build, "numba erosion kernel")
available = _KERNEL.available


def table_erode(table, ranges: np.ndarray, agent_radius: float, cap: float) -> np.ndarray:
    """Free distances ``(m,)`` (m) at `table`'s query directions for hit ``ranges (k,)`` (m)
    along its obstacle directions; equals ``table.erode(ranges, r, cap)`` (numpy path).
    Needs ``agent_radius > 0`` and ``table.alpha_max <= pi / 4`` (the dense rule's cone)."""
    return _KERNEL(
        table._key,
        table._start,
        table.query_of,
        table.cos,
        table.obstacle_dirs,
        table.index.directions,
        np.ascontiguousarray(ranges, dtype=np.float64),
        float(agent_radius),
        float(cap),
        float(table.alpha_max),
    )
