"""The numba kernels behind `planners.perception.cluster_kernels` (imported only by its lazy build).

They live at module level, not inside the build function, so that numba's on-disk cache
(`cache=True`) finds them again in the next process: a jitted closure that calls another
jitted closure is keyed by that dispatcher object, which differs in every process, so the
cache missed on every start (a 2.5-5 s compile on the tracking planner's first step, and a
new ~100 kB cache entry each time).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["components", "groups"]


@numba.njit(cache=True)
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@numba.njit(cache=True)
def components(points, eps):
    n = points.shape[0]
    parent = np.arange(n)
    # sweep along the widest axis: a wall across the sweep axis would put every point
    # in every other's window (the components do not depend on the axis)
    axis, widest = 0, -1.0
    for d in range(3):
        lo, hi = np.inf, -np.inf
        for i in range(n):
            lo, hi = min(lo, points[i, d]), max(hi, points[i, d])
        if hi - lo > widest:
            axis, widest = d, hi - lo
    order = np.argsort(points[:, axis], kind="mergesort")
    eps2 = eps * eps
    for a in range(n):
        i = order[a]
        xi, yi, zi = points[i, 0], points[i, 1], points[i, 2]
        si = points[i, axis]
        for b in range(a + 1, n):
            j = order[b]
            if points[j, axis] - si > eps:
                break
            dx = points[j, 0] - xi
            dy = points[j, 1] - yi
            dz = points[j, 2] - zi
            if dx * dx + dy * dy + dz * dz <= eps2:
                ri, rj = _root(parent, i), _root(parent, j)
                if ri != rj:
                    parent[max(ri, rj)] = min(ri, rj)
    # number the components by their lowest index (scipy's order)
    labels = np.empty(n, dtype=np.int64)
    label_of_root = np.full(n, -1, dtype=np.int64)
    count = 0
    for i in range(n):
        r = _root(parent, i)
        if label_of_root[r] < 0:
            label_of_root[r] = count
            count += 1
        labels[i] = label_of_root[r]
    return labels


@numba.njit(cache=True)
def groups(points, eps):
    labels = components(points, eps)
    n = labels.size
    k = 0
    for i in range(n):
        k = max(k, labels[i] + 1)
    sizes = np.zeros(k, dtype=np.int64)
    for i in range(n):
        sizes[labels[i]] += 1
    # the components of two or more points, in label order, renumbered 0, 1, ...
    new_label = np.full(k, -1, dtype=np.int64)
    starts = [0]
    kept = 0
    for c in range(k):
        if sizes[c] >= 2:
            new_label[c] = kept
            starts.append(starts[-1] + sizes[c])
            kept += 1
    st = np.array(starts, dtype=np.int64)
    fill = st[:-1].copy()
    order = np.empty(st[-1], dtype=np.int64)
    for i in range(n):  # index order within each cluster
        c = new_label[labels[i]]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    return order, st
