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
    from planners.perception import cluster_jit

    points = np.zeros((2, 3))
    cluster_jit.components(points, 0.5)  # compile (or load) now, not inside the first timed step
    cluster_jit.groups(points, 0.5)
    return cluster_jit.components, cluster_jit.groups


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
