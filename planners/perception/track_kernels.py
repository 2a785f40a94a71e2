"""The tracker's per-cluster geometry and its Kalman update, compiled with numba.

`cluster_features` computes, for every cluster of a scan in one pass, what
`planners.perception.tracks.TrackerPart` needs of it: the measured centre (the centroid
moved away from the drone by the view offset) and that shift, the axis-aligned extent,
the largest distance of a point from the drone (the crop test), and the long-flat-cluster
test with its across axis (the aperture rule). The numpy path (`TrackerPart._centre`,
`_aperture_axis`) computes the same quantities per cluster with a dozen small numpy
calls each (about 0.1 ms a cluster in Forest); here the 2 x 2 covariance's eigenvectors
come in closed form, so the numbers agree with numpy's to rounding, not bit for bit
(`tests/perception/test_track_kernels.py`).

`kf_update` is `ConstantVelocityKF.update`'s arithmetic (gain by a 3 x 3 solve, Joseph
form) in one compiled call.

Built lazily (`compiled()`); without numba, or with `_COMPILED = False` (a benchmark's
"old" path), the numpy paths stay. Units: metres, world frame.
"""

from __future__ import annotations

import numpy as np

from sh_gym.lazy_kernel import LazyKernel


def _build_features():
    import numba

    @numba.njit(cache=True)
    def features(pts, starts, p0, view_offset, view_offset_max, aperture_length, ratio2):
        k = starts.size - 1
        cent = np.zeros((k, 3))
        shift = np.zeros(k)
        ext = np.zeros((k, 3))
        far = np.zeros(k)
        flat = np.zeros(k, dtype=np.bool_)
        across = np.zeros((k, 2))
        for j in range(k):
            a, b = starts[j], starts[j + 1]
            n = b - a
            lo = pts[a].copy()
            hi = pts[a].copy()
            s = np.zeros(3)
            for i in range(a, b):
                for d in range(3):
                    v = pts[i, d]
                    s[d] += v
                    lo[d] = min(lo[d], v)
                    hi[d] = max(hi[d], v)
            c = s / n
            ext[j] = hi - lo
            best = 0.0
            for i in range(a, b):
                dx, dy, dz = pts[i, 0] - p0[0], pts[i, 1] - p0[1], pts[i, 2] - p0[2]
                best = max(best, np.sqrt(dx * dx + dy * dy + dz * dz))
            far[j] = best
            lx, ly = c[0] - p0[0], c[1] - p0[1]
            r = np.hypot(lx, ly)
            if view_offset != 0.0 and r >= 1e-6:
                ux, uy = lx / r, ly / r
                amin, amax = np.inf, -np.inf
                for i in range(a, b):
                    q = -pts[i, 0] * uy + pts[i, 1] * ux
                    amin = min(amin, q)
                    amax = max(amax, q)
                sh = min(view_offset * (amax - amin), view_offset_max)
                shift[j] = sh
                c[0] += sh * ux
                c[1] += sh * uy
            cent[j] = c
            if n >= 3:
                mx, my = s[0] / n, s[1] / n
                sxx = sxy = syy = 0.0
                for i in range(a, b):
                    ex, ey = pts[i, 0] - mx, pts[i, 1] - my
                    sxx += ex * ex
                    sxy += ex * ey
                    syy += ey * ey
                sxx, sxy, syy = sxx / (n - 1), sxy / (n - 1), syy / (n - 1)
                half = 0.5 * (sxx - syy)
                root = np.sqrt(half * half + sxy * sxy)
                big = 0.5 * (sxx + syy) + root
                small = 0.5 * (sxx + syy) - root
                if abs(sxy) > 1e-300:
                    mx_, my_ = big - syy, sxy
                    norm = np.hypot(mx_, my_)
                    mx_, my_ = mx_ / norm, my_ / norm
                elif sxx >= syy:
                    mx_, my_ = 1.0, 0.0
                else:
                    mx_, my_ = 0.0, 1.0
                pmin, pmax = np.inf, -np.inf
                for i in range(a, b):
                    q = pts[i, 0] * mx_ + pts[i, 1] * my_
                    pmin = min(pmin, q)
                    pmax = max(pmax, q)
                if pmax - pmin > aperture_length and big >= ratio2 * max(small, 0.0):
                    flat[j] = True
                    across[j, 0], across[j, 1] = -my_, mx_
        return cent, shift, ext, far, flat, across

    pts = np.zeros((3, 3))
    pts[1, 0], pts[2, 1] = 1.0, 1.0
    features(pts, np.array([0, 3]), np.zeros(3), 0.4, 0.25, 1.5, 9.0)  # compile now
    return features


def _build_crop():
    import numba

    @numba.njit(cache=True)
    def crop(points, hits, p0, radius, floor):
        out = np.empty((points.shape[0], 3))
        k = 0
        for i in range(points.shape[0]):
            if not hits[i]:
                continue
            x, y, z = points[i, 0], points[i, 1], points[i, 2]
            if not np.sqrt(x * x + y * y + z * z) <= radius:  # NaN: dropped, as numpy's
                continue
            wz = z + p0[2]
            if wz >= floor:
                out[k, 0], out[k, 1], out[k, 2] = x + p0[0], y + p0[1], wz
                k += 1
        return out[:k].copy()

    crop(np.zeros((1, 3)), np.ones(1, dtype=np.bool_), np.zeros(3), 1.0, 0.0)  # compile now
    return crop


def _build_kf():
    import numba

    @numba.njit(cache=True)
    def update(x, p, z, r):
        s = p[0:3, 0:3].copy()
        for d in range(3):
            s[d, d] += r[d]
        gain = np.linalg.solve(s, np.ascontiguousarray(p[0:3, :])).T.copy()  # (6, 3)
        y = z - x[0:3]
        x_new = x + gain @ y
        i_kh = np.eye(6)
        i_kh[:, 0:3] -= gain
        kr = gain * r.reshape(1, 3)
        p_new = i_kh @ p @ np.ascontiguousarray(i_kh.T) + kr @ np.ascontiguousarray(gain.T)
        return x_new, p_new

    update(np.zeros(6), np.eye(6), np.ones(3), np.ones(3))  # compile now
    return update


FEATURES = LazyKernel(_build_features, "the compiled cluster features")
CROP = LazyKernel(_build_crop, "the compiled cloud crop")
KF = LazyKernel(_build_kf, "the compiled Kalman update")
_COMPILED = True


def compiled() -> bool:
    """True when the kernels may be used (`_COMPILED` and numba builds them)."""
    return _COMPILED and FEATURES.available() and KF.available() and CROP.available()


def cluster_features(clusters, p0, view_offset, view_offset_max, aperture_length, ratio):
    """Per cluster of `clusters` (a list of (k_j, 3) arrays, m) seen from p0 (3,) m:
    (centre (K, 3) m, shift (K,) m, extent (K, 3) m, farthest point's distance from p0
    (K,) m, flat (K,) bool, across (K, 2): the horizontal unit vector across a flat
    cluster, zeros elsewhere). See the module docstring and `TrackerPart`."""
    if not clusters:
        z = np.zeros((0, 3))
        return z, np.zeros(0), z.copy(), np.zeros(0), np.zeros(0, bool), np.zeros((0, 2))
    pts = np.concatenate(clusters)
    starts = np.concatenate([[0], np.cumsum([c.shape[0] for c in clusters])]).astype(np.int64)
    return grouped_features(pts, starts, p0, view_offset, view_offset_max, aperture_length, ratio)


def grouped_features(pts, starts, p0, view_offset, view_offset_max, aperture_length, ratio):
    """`cluster_features` of the clusters `pts[starts[j]:starts[j + 1]]` of one (m, 3)
    array (m; `planners.perception.cluster_kernels.groups` gives this layout)."""
    return FEATURES(
        np.ascontiguousarray(pts, dtype=np.float64),
        np.ascontiguousarray(starts, dtype=np.int64),
        np.ascontiguousarray(p0, dtype=np.float64),
        float(view_offset),
        float(view_offset_max),
        float(aperture_length),
        float(ratio) ** 2,
    )


def crop_world(points, hits, p0, radius: float, floor: float) -> np.ndarray:
    """The hits (rows of `points` (n, 3), drone-centred, world-aligned, m, where `hits`)
    within `radius` m of the drone, moved to the world frame by p0 (3,) m, and at or above
    `floor` m: (k, 3), in ray order (`TrackerPart._world_cloud`'s numbers)."""
    return CROP(
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(hits, dtype=np.bool_),
        np.ascontiguousarray(p0, dtype=np.float64),
        float(radius),
        float(floor),
    )


def kf_update(x: np.ndarray, p: np.ndarray, z: np.ndarray, r: np.ndarray):
    """(x (6,), P (6, 6)) after fusing position z (3,) m with noise variances r (3,) m^2."""
    return KF(x, p, z, r)
