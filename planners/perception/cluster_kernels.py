"""The eps-neighbour graph's connected components of a point cloud, compiled with numba.

`components(points, eps)` labels each point of an (n, 3) cloud (m) with its component of
the graph joining every pair closer than `eps` (m, distance <= eps): labels 0, 1, ... in
the order of each component's lowest point index, the numbering scipy's
`connected_components` gives, so the tracker's clusters (`cluster_cloud`) come out the same
on both paths. A sweep along x (points sorted by x; a pair is tested only while the x
distance is within eps) finds the pairs and a union-find joins them: for the few hundred
points of a scan that is tens of microseconds, where the KD-tree, its pair list and the
sparse graph cost about half a millisecond of Python and allocation.

The kernel is built lazily (`KERNEL.available()`); without numba the caller keeps scipy.
"""

from __future__ import annotations

import numpy as np

from sh_gym.lazy_kernel import LazyKernel


def _build():
    import numba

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

    points = np.zeros((2, 3))
    components(points, 0.5)  # compile now, not inside the first timed step
    groups(points, 0.5)
    return components, groups


KERNEL = LazyKernel(_build, "the compiled eps-graph components")


def _call(which: int, points: np.ndarray, eps: float):
    """Kernel `which` of the built pair (0: components, 1: groups) on a float64 cloud; a
    RuntimeError naming the reason where numba cannot build them."""
    if not KERNEL.available():
        raise RuntimeError(f"{KERNEL.what} unavailable: {KERNEL.error}")
    return KERNEL._kernel[which](np.ascontiguousarray(points, dtype=np.float64), float(eps))


def components(points: np.ndarray, eps: float) -> np.ndarray:
    """Component label (n,) int64 of each point of an (n, 3) float cloud (m) in the graph
    of pairs at distance <= eps (m); labels numbered by each component's lowest index."""
    return _call(0, points, eps)


def groups(points: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The components of two or more points as (order (m,), starts (k + 1,)) int64:
    component j is `points[order[starts[j]:starts[j + 1]]]`, components in the order of
    their lowest point index, points in index order within each (what `components` and a
    stable sort by label give, singletons dropped)."""
    return _call(1, points, eps)
