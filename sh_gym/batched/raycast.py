"""The lidar of N worlds: exact ray casts over worlds x rays x primitives (numba).

The same closed forms as `sh_gym.scenarios.raycast.PrimitiveRaycaster` (slabs for boxes and
cylinder caps, quadratics for spheres and cylinder sides, the floor z = 0 solid below),
evaluated in each primitive's frame (`scene.Scene.orot`), and the same culling: an
obstacle beyond range is skipped, and only rays inside the cone its bounding ball
subtends (and, for vertical cylinders, the heading wedge of its axis circle) are tested.

The cone test runs only on the rays of the body-frame bins (`ray_bins`: bands of body z
by azimuth sectors) that the cone can reach, so the work per obstacle scales with the
rays it subtends rather than with all rays. Vertical cylinders and capsules (Forest's
trees: tall, so their bounding balls are wide) instead take the rays whose world-frame
heading falls in the azimuth sectors of their wedge.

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


@njit(cache=True, inline="always")
def _interval_hit(t_near, t_far):
    if t_near <= t_far and t_far >= 0.0:
        return max(t_near, 0.0)
    return np.inf


@njit(cache=True, inline="always")
def _slab(o, d, h):
    inv = 1.0 / d
    t1 = (-h - o) * inv
    t2 = (h - o) * inv
    if t1 < t2:
        return t1, t2
    return t2, t1


@njit(cache=True)
def _ray_box(lx, ly, lz, dx, dy, dz, s):
    n0, f0 = _slab(lx, dx, s[0])
    n1, f1 = _slab(ly, dy, s[1])
    n2, f2 = _slab(lz, dz, s[2])
    return _interval_hit(max(max(n0, n1), n2), min(min(f0, f1), f2))


@njit(cache=True)
def _ray_cylinder(lx, ly, lz, dx, dy, dz, r, hh):
    cc = lx * lx + ly * ly - r * r
    a = max(dx * dx + dy * dy, _MIN_A)
    b = lx * dx + ly * dy
    disc = b * b - a * cc
    if not disc >= 0.0:
        return np.inf
    sq = math.sqrt(disc)
    inv_a = 1.0 / a
    inv_z = 1.0 / dz
    z1 = (-hh - lz) * inv_z
    z2 = (hh - lz) * inv_z
    return _interval_hit(max((-b - sq) * inv_a, min(z1, z2)), min((sq - b) * inv_a, max(z1, z2)))


@njit(cache=True)
def _ray_sphere(lx, ly, lz, dx, dy, dz, r):
    cc = lx * lx + ly * ly + lz * lz - r * r
    b = lx * dx + ly * dy + lz * dz
    disc = b * b - cc
    if not disc >= 0.0:
        return np.inf
    sq = math.sqrt(disc)
    return _interval_hit(-b - sq, sq - b)


@njit(cache=True)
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
        return _ray_box(lx, ly, lz, dx, dy, dz, size)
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
    rays (n,)) int64: the rays of bin k*sectors + b are rays[start[kb]:start[kb + 1]]."""
    d = np.asarray(dirs, dtype=float)
    band = np.minimum((d[:, 2] + 1.0) * 0.5 * bands, bands - 1).astype(np.int64)
    az = (np.arctan2(d[:, 1], d[:, 0]) + math.pi) / (2 * math.pi) * sectors
    sector = np.minimum(az, sectors - 1).astype(np.int64) % sectors
    key = band * sectors + sector
    rays = np.argsort(key, kind="stable").astype(np.int64)
    start = np.searchsorted(key[rays], np.arange(bands * sectors + 1)).astype(np.int64)
    return start, rays


_SECTORS = 128  # world-azimuth sectors for vertical cylinders and capsules
_MARGIN = 1e-9  # m: slack on the lower bounds, so the early exit never drops a nearer hit


@njit(cache=True, inline="always")
def _diamond(x, y):
    """A cheap angle of (x, y) in [0, 4), increasing with atan2(y, x) taken in [0, 2 pi)."""
    if y >= 0.0:
        return y / (x + y) if x >= 0.0 else 1.0 - x / (-x + y)
    return 2.0 - y / (-x - y) if x < 0.0 else 3.0 + x / (x - y)


@njit(cache=True)
def _sort_by_azimuth(wd, sec, sec_start, sec_rays):
    """Counting sort of the non-vertical world rays into `_SECTORS` azimuth sectors.

    `sec` (n_rays + _SECTORS,) is scratch; rays of sector k: sec_rays[sec_start[k]:sec_start[k+1]].
    """
    nr = wd.shape[0]
    sec_start[:] = 0
    for j in range(nr):
        if wd[j, 3] > 0.0:
            k = min(int(_diamond(wd[j, 0], wd[j, 1]) * (_SECTORS / 4.0)), _SECTORS - 1)
        else:
            k = -1  # vertical: no heading (never meets a vertical cylinder from outside)
        sec[j] = k
        if k >= 0:
            sec_start[k + 1] += 1
    for k in range(_SECTORS):
        sec_start[k + 1] += sec_start[k]
        sec[nr + k] = sec_start[k]  # fill pointers
    for j in range(nr):
        k = sec[j]
        if k >= 0:
            sec_rays[sec[nr + k]] = j
            sec[nr + k] += 1


@njit(cache=True, inline="always")
def _sector_of(angle):
    a = angle % (2 * math.pi)
    return min(int(_diamond(math.cos(a), math.sin(a)) * (_SECTORS / 4.0)), _SECTORS - 1)


@njit(cache=True, inline="always")
def _test_ray(j, wd, t_lo, inside, ux, uy, uz, cos_half, wcos, hx, hy, kind, rot, size,
              lx, ly, lz, out):  # fmt: skip
    """Lower out[j] to ray j's entry into one obstacle, after the cheap rejections: a hit
    nearer than the obstacle can be (t_lo), outside its bounding cone, outside its wedge."""
    if out[j] < t_lo:
        return
    dx, dy, dz = wd[j, 0], wd[j, 1], wd[j, 2]
    if not inside and ux * dx + uy * dy + uz * dz < cos_half:
        return
    if wcos > -2.0 and wd[j, 3] > 0.0 and (hx * dx + hy * dy) * wd[j, 3] < wcos:
        return
    ldx = rot[0] * dx + rot[3] * dy + rot[6] * dz
    ldy = rot[1] * dx + rot[4] * dy + rot[7] * dz
    ldz = rot[2] * dx + rot[5] * dy + rot[8] * dz
    t = ray_primitive(kind, rot, size, lx, ly, lz, ldx, ldy, ldz)
    if t < out[j]:
        out[j] = t


@njit(cache=True, inline="always")
def scratch(n_rays, capacity):
    """(wd (n_rays, 4), sec, sec_start, sec_rays, lo, order): work arrays of `cast_world`."""
    return (
        np.empty((n_rays, 4)),
        np.empty(n_rays + _SECTORS, np.int64),
        np.empty(_SECTORS + 1, np.int64),
        np.empty(n_rays, np.int64),
        np.empty(capacity),
        np.empty(capacity, np.int64),
    )


@njit(cache=True)
def cast_world(o, R, dirs, bin_start, bin_rays, max_range, n_obs, okind, oc, orot, osz, obr,
               out, work):  # fmt: skip
    """One world's ray distances (m) into out (n_rays,); see the module doc.

    `R` (9,) row-major body->world rotation; `work` = `scratch(n_rays, capacity)`.
    """
    wd, sec, sec_start, sec_rays, lo, order = work
    nr = dirs.shape[0]
    n_bins = bin_start.shape[0] - 1
    bands = 16
    sectors = n_bins // bands
    for j in range(nr):  # world-frame ray directions, and 1 / their horizontal length
        bx, by, bz = dirs[j, 0], dirs[j, 1], dirs[j, 2]
        wx = R[0] * bx + R[1] * by + R[2] * bz
        wy = R[3] * bx + R[4] * by + R[5] * bz
        wz = R[6] * bx + R[7] * by + R[8] * bz
        wd[j, 0], wd[j, 1], wd[j, 2] = wx, wy, wz
        hn = math.sqrt(wx * wx + wy * wy)
        wd[j, 3] = 1.0 / hn if hn > 0.0 else 0.0
        out[j] = o[2] / -wz if wz < 0.0 else np.inf
    if o[2] <= 0.0:
        out[:] = 0.0
        return
    # obstacles in range, nearest possible hit first, so later ones are mostly skipped
    nc = 0
    for m in range(n_obs):
        rx, ry, rz = oc[m, 0] - o[0], oc[m, 1] - o[1], oc[m, 2] - o[2]
        t_lo = math.sqrt(rx * rx + ry * ry + rz * rz) - obr[m]
        if t_lo > max_range:
            continue
        kind = okind[m]
        if (kind == CYLINDER or kind == CAPSULE) and _vertical(orot[m]):
            t_lo = max(t_lo, math.sqrt(rx * rx + ry * ry) - osz[m, 0])
        t_lo -= _MARGIN
        q = nc
        while q > 0 and lo[q - 1] > t_lo:
            lo[q], order[q] = lo[q - 1], order[q - 1]
            q -= 1
        lo[q], order[q] = t_lo, m
        nc += 1
    sorted_az = False
    for c in range(nc):
        m, t_lo = order[c], lo[c]
        rx, ry, rz = oc[m, 0] - o[0], oc[m, 1] - o[1], oc[m, 2] - o[2]
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        r = obr[m]
        inside = dist <= r
        if inside:
            cos_half, ux, uy, uz = -2.0, 0.0, 0.0, 0.0
        else:
            cos_half = math.sqrt(min(max(1.0 - (r / dist) ** 2, 0.0), 1.0)) - 1e-9
            ux, uy, uz = rx / dist, ry / dist, rz / dist
        kind, rot, size = okind[m], orot[m], osz[m]
        # wedge of a vertical cylinder's (or capsule's) axis circle
        wcos, hx, hy = -2.0, 0.0, 0.0
        if (kind == CYLINDER or kind == CAPSULE) and _vertical(rot):
            dxy = math.sqrt(rx * rx + ry * ry)
            if dxy > size[0]:
                wcos = math.sqrt(min(max(1.0 - (size[0] / dxy) ** 2, 0.0), 1.0)) - 1e-9
                hx, hy = rx / dxy, ry / dxy
        # the ray origin in the primitive's frame (rot^T (o - c))
        px, py, pz = -rx, -ry, -rz
        lx = rot[0] * px + rot[3] * py + rot[6] * pz
        ly = rot[1] * px + rot[4] * py + rot[7] * pz
        lz = rot[2] * px + rot[5] * py + rot[8] * pz
        if wcos > -2.0:  # a vertical cylinder or capsule seen from outside its circle
            if not sorted_az:
                _sort_by_azimuth(wd, sec, sec_start, sec_rays)
                sorted_az = True
            centre = math.atan2(hy, hx)
            half = math.acos(min(wcos + 1e-9, 1.0)) + 1e-6
            s0, s1 = _sector_of(centre - half), _sector_of(centre + half)
            n_sec = (s1 - s0) % _SECTORS + 1
            if half > 0.5 * math.pi:
                n_sec = _SECTORS
            for ss in range(s0, s0 + n_sec):
                k = ss % _SECTORS
                for q in range(sec_start[k], sec_start[k + 1]):
                    _test_ray(sec_rays[q], wd, t_lo, inside, ux, uy, uz, cos_half, wcos, hx, hy,
                              kind, rot, size, lx, ly, lz, out)  # fmt: skip
            continue
        if inside or cos_half <= 0.0:
            for j in range(nr):
                _test_ray(j, wd, t_lo, inside, ux, uy, uz, cos_half, wcos, hx, hy, kind, rot,
                          size, lx, ly, lz, out)  # fmt: skip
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
        if beta - theta <= 0.0 or beta + theta >= math.pi:
            b0, b1 = 0, sectors - 1
        else:
            half = math.asin(min(1.0, math.sin(theta) / math.sin(beta))) + 1e-6
            phi = math.atan2(byu, bxu) + math.pi
            scale = sectors / (2 * math.pi)
            b0 = int(math.floor((phi - half) * scale))
            b1 = int(math.floor((phi + half) * scale))
            if b1 - b0 + 1 >= sectors:
                b0, b1 = 0, sectors - 1
        for k in range(k0, k1 + 1):
            for bb in range(b0, b1 + 1):
                kb = k * sectors + bb % sectors
                for q in range(bin_start[kb], bin_start[kb + 1]):
                    _test_ray(bin_rays[q], wd, t_lo, inside, ux, uy, uz, cos_half, wcos, hx, hy,
                              kind, rot, size, lx, ly, lz, out)  # fmt: skip
    for j in range(nr):
        if out[j] > max_range:
            out[j] = np.inf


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
    bin_start, bin_rays = bins
    n = pos.shape[0]
    nch = n_chunks(n)
    for c in prange(nch):
        work = scratch(dirs.shape[0], okind.shape[1])
        R = np.empty(9)
        i0, i1 = chunk_bounds(c, nch, n)
        for i in range(i0, i1):
            if active[i]:
                quat_to_matrix(quat[i], R)
                cast_world(pos[i], R, dirs, bin_start, bin_rays, max_range, n_obs[i], okind[i],
                           oc[i], orot[i], osz[i], obr[i], out[i], work)  # fmt: skip
