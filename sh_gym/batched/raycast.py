"""The lidar of N worlds: exact ray casts over worlds x rays x primitives (numba).

The same closed forms as `sh_gym.scenarios.raycast.PrimitiveRaycaster` (slabs for boxes and
cylinder caps, quadratics for spheres and cylinder sides, the floor z = 0 solid below),
evaluated in each primitive's frame (`scene.Scene.orot`), and the same culling: an
obstacle beyond range is skipped, and only rays inside the cone its bounding ball
subtends (and, for vertical cylinders, the heading wedge of its axis circle) are tested.

The cone test runs only on the rays of the body-frame bins (`ray_bins`: bands of body z
by azimuth sectors) that the cone can reach, so the work per obstacle scales with the
rays it subtends rather than with all rays. The rays are kept in bin order as a structure
of arrays, so the bins of one band are one contiguous run, and each shape's closed form
runs over a run in a branch-free loop that LLVM can vectorise (the cone test is a
mask). Vertical cylinders and capsules (Forest's trees: tall, so their bounding balls are
wide) instead take the rays whose world-frame heading falls in the azimuth sectors of
their wedge, from a copy of the rays sorted by heading once per world and step (when at
least `_WEDGE_MIN` are in range; fewer go through the bins). Everything is rebuilt from
the current pose and obstacle centres each step, so moving obstacles need nothing more.

`scan_worlds(...)` writes distances (m) into `out` (N, n_rays): the first surface along
each world-frame ray (body directions rotated by the drone's attitude), `inf` beyond
`max_range`; 0 on every ray when the sensor is at or below the floor, and 0 on rays that
start inside an obstacle. `sh_gym.batched.vector_env` turns them into lidar ranges as
`sh_gym.sim.lidar.Lidar.scan` does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sh_gym.batched.collision import BOX, CAPSULE, CYLINDER, SPHERE
from sh_gym.batched.quat import quat_to_matrix

_MIN_A = 1e-18  # as sh_gym.sim.raycast


# The closed forms below are written without early returns (a miss is selected at the end),
# so the loops over contiguous rays in `_run` can vectorise; the results are those of
# the branchy forms, since a branch taken on a miss returned inf either way.
@njit(cache=True, inline="always")
def _interval_hit(t_near, t_far):
    return max(t_near, 0.0) if (t_near <= t_far) & (t_far >= 0.0) else np.inf


@njit(cache=True, inline="always")
def _slab(o, d, h):
    inv = 1.0 / d
    t1 = (-h - o) * inv
    t2 = (h - o) * inv
    less = t1 < t2
    return (t1 if less else t2), (t2 if less else t1)


@njit(cache=True, inline="always")
def _ray_box(lx, ly, lz, dx, dy, dz, s0, s1, s2):
    n0, f0 = _slab(lx, dx, s0)
    n1, f1 = _slab(ly, dy, s1)
    n2, f2 = _slab(lz, dz, s2)
    return _interval_hit(max(max(n0, n1), n2), min(min(f0, f1), f2))


@njit(cache=True, inline="always")
def _ray_cylinder(lx, ly, lz, dx, dy, dz, r, hh):
    cc = lx * lx + ly * ly - r * r
    a = max(dx * dx + dy * dy, _MIN_A)
    b = lx * dx + ly * dy
    disc = b * b - a * cc
    sq = math.sqrt(max(disc, 0.0))
    inv_a = 1.0 / a
    inv_z = 1.0 / dz
    z1 = (-hh - lz) * inv_z
    z2 = (hh - lz) * inv_z
    t = _interval_hit(max((-b - sq) * inv_a, min(z1, z2)), min((sq - b) * inv_a, max(z1, z2)))
    return t if disc >= 0.0 else np.inf


@njit(cache=True, inline="always")
def _ray_sphere(lx, ly, lz, dx, dy, dz, r):
    cc = lx * lx + ly * ly + lz * lz - r * r
    b = lx * dx + ly * dy + lz * dz
    disc = b * b - cc
    sq = math.sqrt(max(disc, 0.0))
    t = _interval_hit(-b - sq, sq - b)
    return t if disc >= 0.0 else np.inf


@njit(cache=True, inline="always")
def _ray_capsule(lx, ly, lz, dx, dy, dz, r, hh):
    # convex union of a side cylinder and two end balls: the first entry is the least
    t = _ray_cylinder(lx, ly, lz, dx, dy, dz, r, hh)
    t = min(t, _ray_sphere(lx, ly, lz - hh, dx, dy, dz, r))
    return min(t, _ray_sphere(lx, ly, lz + hh, dx, dy, dz, r))


@njit(cache=True)
def ray_primitive(kind, rot, size, lx, ly, lz, dx, dy, dz):
    """Entry distance (m) of a ray from (lx, ly, lz) along unit (dx, dy, dz), both already in
    the primitive's frame, into one primitive; `inf` if it misses."""
    if kind == BOX:
        return _ray_box(lx, ly, lz, dx, dy, dz, size[0], size[1], size[2])
    if kind == CYLINDER:
        return _ray_cylinder(lx, ly, lz, dx, dy, dz, size[0], size[1])
    if kind == SPHERE:
        return _ray_sphere(lx, ly, lz, dx, dy, dz, size[0])
    if kind == CAPSULE:
        return _ray_capsule(lx, ly, lz, dx, dy, dz, size[0], size[1])
    return np.inf


@njit(cache=True)
def _vertical(rot):
    return rot[8] == 1.0 and rot[2] == 0.0 and rot[5] == 0.0


def ray_bins(dirs: np.ndarray, bands: int = 16, sectors: int = 32):
    """Bins of fixed body-frame rays (n, 3) for cone culling: `bands` equal-height bands of
    body z, each cut into `sectors` azimuth sectors. Returns (start (bands*sectors + 1,),
    rays (n,), sorted (3, n)): the rays of bin k*sectors + b are rays[start[kb]:start[kb + 1]]
    (int64), and sorted[:, q] is ray rays[q] (float64), so a run of bins is a run of columns."""
    d = np.asarray(dirs, dtype=float)
    band = np.minimum((d[:, 2] + 1.0) * 0.5 * bands, bands - 1).astype(np.int64)
    az = (np.arctan2(d[:, 1], d[:, 0]) + math.pi) / (2 * math.pi) * sectors
    sector = np.minimum(az, sectors - 1).astype(np.int64) % sectors
    key = band * sectors + sector
    rays = np.argsort(key, kind="stable").astype(np.int64)
    start = np.searchsorted(key[rays], np.arange(bands * sectors + 1)).astype(np.int64)
    return start, rays, np.ascontiguousarray(d[rays].T)


_SECTORS = 128  # world-azimuth sectors for vertical cylinders and capsules
# vertical cylinders and capsules in range from which sorting the rays by heading pays
_WEDGE_MIN = 4


@njit(cache=True, inline="always")
def _diamond(x, y):
    """A cheap angle of (x, y) in [0, 4), increasing with atan2(y, x) taken in [0, 2 pi)."""
    if y >= 0.0:
        return y / (x + y) if x >= 0.0 else 1.0 - x / (-x + y)
    return 2.0 - y / (-x - y) if x < 0.0 else 3.0 + x / (x - y)


@njit(cache=True, inline="always")
def _sector(x, y):
    return min(int(_diamond(x, y) * (_SECTORS / 4.0)), _SECTORS - 1)


@njit(cache=True)
def _sort_by_azimuth(wd, sec, sec_start, sec_rays, ws, rs):
    """Counting sort of the non-vertical world rays into `_SECTORS` azimuth sectors.

    The rays of sector k are sec_rays[sec_start[k]:sec_start[k + 1]] (columns of wd);
    ws[:, p] is column sec_rays[p] of wd, so a run of sectors is a run of columns of ws,
    and rs (their ranges in that order) is set to inf. `sec` (n_rays + _SECTORS,) is scratch.
    """
    nr = wd.shape[1]
    sec_start[:] = 0
    for q in range(nr):
        # vertical rays have no heading (and never meet a vertical cylinder from outside)
        k = _sector(wd[0, q], wd[1, q]) if wd[3, q] > 0.0 else -1
        sec[q] = k
        if k >= 0:
            sec_start[k + 1] += 1
    for k in range(_SECTORS):
        sec_start[k + 1] += sec_start[k]
        sec[nr + k] = sec_start[k]  # fill pointers
    for q in range(nr):
        k = sec[q]
        if k >= 0:
            p = sec[nr + k]
            sec_rays[p] = q
            for b in range(4):
                ws[b, p] = wd[b, q]
            rs[p] = np.inf
            sec[nr + k] += 1


@njit(cache=True)
def _run_wedge(p0, p1, ws, ux, uy, uz, cos_half, wcos, hx, hy, kind, size, lx, ly, lz, rs):
    """Rays p0..p1 - 1 of the azimuth-sorted `ws` against a vertical cylinder or capsule
    (local frame = world frame up to its centre), where inside its bounding cone and its
    axis circle's heading wedge; branch-free, so it can vectorise."""
    wx, wy, wz, wh = ws[0], ws[1], ws[2], ws[3]
    r, hh = size[0], size[1]
    if kind == CYLINDER:
        for p in range(p0, p1):
            dx, dy, dz = wx[p], wy[p], wz[p]
            t = _ray_cylinder(lx, ly, lz, dx, dy, dz, r, hh)
            ok = (ux * dx + uy * dy + uz * dz >= cos_half) & (hx * dx + hy * dy >= wcos * wh[p])
            v = rs[p]
            rs[p] = t if ok & (t < v) else v
    else:
        for p in range(p0, p1):
            dx, dy, dz = wx[p], wy[p], wz[p]
            t = _ray_capsule(lx, ly, lz, dx, dy, dz, r, hh)
            ok = (ux * dx + uy * dy + uz * dz >= cos_half) & (hx * dx + hy * dy >= wcos * wh[p])
            v = rs[p]
            rs[p] = t if ok & (t < v) else v


@njit(cache=True)
def _run(q0, q1, wd, ux, uy, uz, cos_half, kind, rot, size, lx, ly, lz, out):
    """Rays q0..q1 - 1 (contiguous) against one obstacle, where inside its bounding cone
    (cos_half = -2: every ray); a loop per shape, free of branches, so it can vectorise."""
    wx, wy, wz = wd[0], wd[1], wd[2]
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = (rot[0], rot[1], rot[2], rot[3], rot[4], rot[5],
                                          rot[6], rot[7], rot[8])  # fmt: skip
    s0, s1, s2 = size[0], size[1], size[2]
    if kind == BOX:
        for q in range(q0, q1):
            dx, dy, dz = wx[q], wy[q], wz[q]
            t = _ray_box(lx, ly, lz, r0 * dx + r3 * dy + r6 * dz, r1 * dx + r4 * dy + r7 * dz,
                         r2 * dx + r5 * dy + r8 * dz, s0, s1, s2)  # fmt: skip
            v = out[q]
            out[q] = t if (t < v) & (ux * dx + uy * dy + uz * dz >= cos_half) else v
    elif kind == SPHERE:
        for q in range(q0, q1):
            dx, dy, dz = wx[q], wy[q], wz[q]
            t = _ray_sphere(lx, ly, lz, r0 * dx + r3 * dy + r6 * dz, r1 * dx + r4 * dy + r7 * dz,
                            r2 * dx + r5 * dy + r8 * dz, s0)  # fmt: skip
            v = out[q]
            out[q] = t if (t < v) & (ux * dx + uy * dy + uz * dz >= cos_half) else v
    elif kind == CYLINDER:
        for q in range(q0, q1):
            dx, dy, dz = wx[q], wy[q], wz[q]
            t = _ray_cylinder(lx, ly, lz, r0 * dx + r3 * dy + r6 * dz,
                              r1 * dx + r4 * dy + r7 * dz, r2 * dx + r5 * dy + r8 * dz, s0,
                              s1)  # fmt: skip
            v = out[q]
            out[q] = t if (t < v) & (ux * dx + uy * dy + uz * dz >= cos_half) else v
    elif kind == CAPSULE:
        for q in range(q0, q1):
            dx, dy, dz = wx[q], wy[q], wz[q]
            t = _ray_capsule(lx, ly, lz, r0 * dx + r3 * dy + r6 * dz,
                             r1 * dx + r4 * dy + r7 * dz, r2 * dx + r5 * dy + r8 * dz, s0,
                             s1)  # fmt: skip
            v = out[q]
            out[q] = t if (t < v) & (ux * dx + uy * dy + uz * dz >= cos_half) else v


@njit(cache=True, inline="always")
def scratch(n_rays, capacity):
    """Work arrays of `cast_world`: (wd (4, n_rays), ranges in bin order (n_rays,), sec,
    sec_start, sec_rays, order (capacity,), ws (4, n_rays), rs (n_rays,))."""
    return (
        np.empty((4, n_rays)),
        np.empty(n_rays),
        np.empty(n_rays + _SECTORS, np.int64),
        np.empty(_SECTORS + 1, np.int64),
        np.empty(n_rays, np.int64),
        np.empty(capacity, np.int64),
        np.empty((4, n_rays)),
        np.empty(n_rays),
    )


@njit(cache=True)
def cast_world(o, R, bins, max_range, n_obs, okind, oc, orot, osz, obr, out, work):
    """One world's ray distances (m) into out (n_rays,); see the module doc.

    `R` (9,) row-major body->world rotation; `bins` = `ray_bins(dirs)`; `work` =
    `scratch(n_rays, capacity)`. The rays are processed in bin order (column q of `wd` is
    ray bin_rays[q]), so a run of bins is a run of contiguous columns.
    """
    bin_start, bin_rays, bdir = bins
    wd, rng, sec, sec_start, sec_rays, order, ws, rs = work
    nr = bin_rays.shape[0]
    bands = 16
    sectors = (bin_start.shape[0] - 1) // bands
    bdx, bdy, bdz = bdir[0], bdir[1], bdir[2]
    for q in range(nr):  # world-frame ray directions and their horizontal length
        bx, by, bz = bdx[q], bdy[q], bdz[q]
        wx = R[0] * bx + R[1] * by + R[2] * bz
        wy = R[3] * bx + R[4] * by + R[5] * bz
        wz = R[6] * bx + R[7] * by + R[8] * bz
        wd[0, q], wd[1, q], wd[2, q] = wx, wy, wz
        wd[3, q] = math.sqrt(wx * wx + wy * wy)
        rng[q] = o[2] / -wz if wz < 0.0 else np.inf
    if o[2] <= 0.0:
        out[:] = 0.0
        return
    # obstacles in range, and whether enough vertical cylinders are for sorting by heading
    nc = n_tall = 0
    for m in range(n_obs):
        rx, ry, rz = oc[m, 0] - o[0], oc[m, 1] - o[1], oc[m, 2] - o[2]
        if math.sqrt(rx * rx + ry * ry + rz * rz) - obr[m] > max_range:
            continue
        kind = okind[m]
        if (kind == CYLINDER or kind == CAPSULE) and _vertical(orot[m]):
            n_tall += 1
        order[nc] = m
        nc += 1
    sorted_az = False
    for c in range(nc):
        m = order[c]
        rx, ry, rz = oc[m, 0] - o[0], oc[m, 1] - o[1], oc[m, 2] - o[2]
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        r = obr[m]
        if dist <= r:  # inside the bounding ball: every ray
            cos_half, ux, uy, uz = -2.0, 0.0, 0.0, 0.0
        else:
            cos_half = math.sqrt(min(max(1.0 - (r / dist) ** 2, 0.0), 1.0)) - 1e-9
            ux, uy, uz = rx / dist, ry / dist, rz / dist
        kind, rot, size = okind[m], orot[m], osz[m]
        # the ray origin in the primitive's frame (rot^T (o - c))
        px, py, pz = -rx, -ry, -rz
        lx = rot[0] * px + rot[3] * py + rot[6] * pz
        ly = rot[1] * px + rot[4] * py + rot[7] * pz
        lz = rot[2] * px + rot[5] * py + rot[8] * pz
        dxy = math.sqrt(rx * rx + ry * ry)
        wedge = n_tall >= _WEDGE_MIN and (kind == CYLINDER or kind == CAPSULE)
        if wedge and _vertical(rot) and dxy > size[0]:
            # seen from outside its axis circle: the rays in the heading wedge of that circle
            wcos = math.sqrt(min(max(1.0 - (size[0] / dxy) ** 2, 0.0), 1.0)) - 1e-9
            hx, hy = rx / dxy, ry / dxy
            if not sorted_az:
                _sort_by_azimuth(wd, sec, sec_start, sec_rays, ws, rs)
                sorted_az = True
            # the wedge's edges, widened by a margin, rotated from the heading (no trig)
            ch = min(wcos + 1e-9, 1.0)
            sh = math.sqrt(max(1.0 - ch * ch, 0.0))
            ce, se = math.cos(1e-6), math.sin(1e-6)
            ch, sh = ch * ce - sh * se, sh * ce + ch * se
            if ch < 0.0:  # wider than a half-turn (never, from outside the circle)
                s0, s_end = 0, _SECTORS
            else:
                s0 = _sector(hx * ch + hy * sh, hy * ch - hx * sh)
                s1 = _sector(hx * ch - hy * sh, hy * ch + hx * sh)
                s_end = s0 + (s1 - s0) % _SECTORS + 1
            _run_wedge(sec_start[s0], sec_start[min(s_end, _SECTORS)], ws, ux, uy, uz, cos_half,
                       wcos, hx, hy, kind, size, lx, ly, lz, rs)  # fmt: skip
            if s_end > _SECTORS:
                _run_wedge(sec_start[0], sec_start[s_end - _SECTORS], ws, ux, uy, uz, cos_half,
                           wcos, hx, hy, kind, size, lx, ly, lz, rs)  # fmt: skip
            continue
        if cos_half <= 0.0:
            _run(0, nr, wd, ux, uy, uz, cos_half, kind, rot, size, lx, ly, lz, rng)
            continue
        # the cone's axis in the body frame, and the bins it can reach (with a margin)
        bxu = R[0] * ux + R[3] * uy + R[6] * uz
        byu = R[1] * ux + R[4] * uy + R[7] * uz
        bzu = R[2] * ux + R[5] * uy + R[8] * uz
        beta = math.acos(min(max(bzu, -1.0), 1.0))
        theta = math.acos(min(cos_half, 1.0)) + 1e-6
        z_lo = math.cos(min(math.pi, beta + theta)) - 1e-9
        z_hi = math.cos(max(0.0, beta - theta)) + 1e-9
        k0 = min(max(int(math.floor((z_lo + 1.0) * 0.5 * bands)), 0), bands - 1)
        k1 = min(max(int(math.floor((z_hi + 1.0) * 0.5 * bands)), 0), bands - 1)
        b0, b1 = 0, sectors - 1
        if beta - theta > 0.0 and beta + theta < math.pi:
            half = math.asin(min(1.0, math.sin(theta) / math.sin(beta))) + 1e-6
            phi = math.atan2(byu, bxu) + math.pi
            scale = sectors / (2 * math.pi)
            b0 = int(math.floor((phi - half) * scale))
            b1 = int(math.floor((phi + half) * scale))
            if b1 - b0 + 1 >= sectors:
                b0, b1 = 0, sectors - 1
        for k in range(k0, k1 + 1):  # each band's sectors b0..b1 are one or two runs of rays
            base = k * sectors
            if b0 < 0:
                _run(bin_start[base + b0 + sectors], bin_start[base + sectors], wd, ux, uy, uz,
                     cos_half, kind, rot, size, lx, ly, lz, rng)  # fmt: skip
                _run(bin_start[base], bin_start[base + b1 + 1], wd, ux, uy, uz, cos_half, kind,
                     rot, size, lx, ly, lz, rng)  # fmt: skip
            elif b1 >= sectors:
                _run(bin_start[base + b0], bin_start[base + sectors], wd, ux, uy, uz, cos_half,
                     kind, rot, size, lx, ly, lz, rng)  # fmt: skip
                _run(bin_start[base], bin_start[base + b1 - sectors + 1], wd, ux, uy, uz,
                     cos_half, kind, rot, size, lx, ly, lz, rng)  # fmt: skip
            else:
                _run(bin_start[base + b0], bin_start[base + b1 + 1], wd, ux, uy, uz, cos_half,
                     kind, rot, size, lx, ly, lz, rng)  # fmt: skip
    if sorted_az:
        for p in range(sec_start[_SECTORS]):
            q = sec_rays[p]
            rng[q] = min(rng[q], rs[p])
    for q in range(nr):
        v = rng[q]
        out[bin_rays[q]] = v if v <= max_range else np.inf


@njit(cache=True, inline="always")
def chunk_bounds(c, n_chunks, n):
    """Worlds [start, stop) of chunk c of n_chunks over n worlds."""
    return c * n // n_chunks, (c + 1) * n // n_chunks


_CHUNK = 4  # worlds per prange iteration, which allocates its work arrays once


@njit(cache=True, inline="always")
def n_chunks(n):
    """How many chunks of at most `_CHUNK` worlds `prange` splits n worlds into."""
    return (n + _CHUNK - 1) // _CHUNK


@njit(cache=True, parallel=True)
def scan_worlds(pos, quat, dirs, bins, max_range, active, n_obs, okind, oc, orot, osz, obr,
                out):  # fmt: skip
    """Ray distances (m) for every active world into `out` (N, n_rays); see the module doc.

    `dirs` (n_rays, 3) body-frame unit rays, `bins` = `ray_bins(dirs)`; `pos` (N, 3),
    `quat` (N, 4) x, y, z, w.
    """
    n = pos.shape[0]
    nch = n_chunks(n)
    for c in prange(nch):
        work = scratch(dirs.shape[0], okind.shape[1])
        R = np.empty(9)
        i0, i1 = chunk_bounds(c, nch, n)
        for i in range(i0, i1):
            if active[i]:
                quat_to_matrix(quat[i], R)
                cast_world(pos[i], R, bins, max_range, n_obs[i], okind[i], oc[i], orot[i],
                           osz[i], obr[i], out[i], work)  # fmt: skip
