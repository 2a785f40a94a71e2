"""The lidar of N worlds: exact ray casts over worlds x rays x primitives (numba).

The same closed forms as `sh_gym.sim.raycast.PrimitiveRaycaster` (slabs for boxes and
cylinder caps, quadratics for spheres and cylinder sides, the floor z = 0 solid below),
evaluated in each primitive's frame (`scene.Scene.orot`), and the same culling: an
obstacle beyond range is skipped, and only rays inside the cone its bounding ball
subtends (and, for vertical cylinders, the heading wedge of its axis circle) are tested.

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


@njit(cache=True)
def _cast_one(o, R, dirs, max_range, n_obs, okind, oc, orot, osz, obr, out, wd):
    nr = dirs.shape[0]
    for j in range(nr):  # world-frame ray directions
        bx, by, bz = dirs[j, 0], dirs[j, 1], dirs[j, 2]
        wd[0, j] = R[0] * bx + R[1] * by + R[2] * bz
        wd[1, j] = R[3] * bx + R[4] * by + R[5] * bz
        wd[2, j] = R[6] * bx + R[7] * by + R[8] * bz
    if o[2] <= 0.0:
        out[:] = 0.0
        return
    for j in range(nr):
        out[j] = o[2] / -wd[2, j] if wd[2, j] < 0.0 else np.inf
    for m in range(n_obs):
        rx, ry, rz = oc[m, 0] - o[0], oc[m, 1] - o[1], oc[m, 2] - o[2]
        dist = math.sqrt(rx * rx + ry * ry + rz * rz)
        r = obr[m]
        if dist - r > max_range:
            continue
        inside = dist <= r
        if inside:
            cos_half, ux, uy, uz = -2.0, 0.0, 0.0, 0.0
        else:
            cos_half = math.sqrt(min(max(1.0 - (r / dist) ** 2, 0.0), 1.0)) - 1e-9
            ux, uy, uz = rx / dist, ry / dist, rz / dist
        kind, rot, size = okind[m], orot[m], osz[m]
        # wedge of a vertical cylinder's (or capsule's) axis circle
        wedge = (kind == CYLINDER or kind == CAPSULE) and _vertical(rot)
        wcos, hx, hy = -2.0, 0.0, 0.0
        if wedge:
            dxy = math.sqrt(rx * rx + ry * ry)
            if dxy > size[0]:
                wcos = math.sqrt(min(max(1.0 - (size[0] / dxy) ** 2, 0.0), 1.0)) - 1e-9
                hx, hy = rx / dxy, ry / dxy
        # the ray origin in the primitive's frame (rot^T (o - c))
        px, py, pz = -rx, -ry, -rz
        lx = rot[0] * px + rot[3] * py + rot[6] * pz
        ly = rot[1] * px + rot[4] * py + rot[7] * pz
        lz = rot[2] * px + rot[5] * py + rot[8] * pz
        for j in range(nr):
            dx, dy, dz = wd[0, j], wd[1, j], wd[2, j]
            if not inside and ux * dx + uy * dy + uz * dz < cos_half:
                continue
            if wcos > -2.0:
                hn = math.sqrt(dx * dx + dy * dy)
                if hn > 0.0 and (hx * dx + hy * dy) / hn < wcos:
                    continue
            ldx = rot[0] * dx + rot[3] * dy + rot[6] * dz
            ldy = rot[1] * dx + rot[4] * dy + rot[7] * dz
            ldz = rot[2] * dx + rot[5] * dy + rot[8] * dz
            t = ray_primitive(kind, rot, size, lx, ly, lz, ldx, ldy, ldz)
            if t < out[j]:
                out[j] = t
    for j in range(nr):
        if out[j] > max_range:
            out[j] = np.inf


@njit(cache=True, parallel=True)
def scan_worlds(pos, quat, dirs, max_range, active, n_obs, okind, oc, orot, osz, obr, out):
    """Ray distances (m) for every active world into `out` (N, n_rays); see the module doc.

    `dirs` (n_rays, 3) body-frame unit rays; `pos` (N, 3), `quat` (N, 4) x, y, z, w.
    """
    n = pos.shape[0]
    for i in prange(n):
        if active[i]:
            _scan_world(pos[i], quat[i], dirs, max_range, n_obs[i], okind[i], oc[i], orot[i],
                        osz[i], obr[i], out[i])  # fmt: skip


@njit(cache=True)
def _scan_world(o, q, dirs, max_range, n_obs, okind, oc, orot, osz, obr, out):
    R = np.empty(9)
    quat_to_matrix(q, R)
    wd = np.empty((3, dirs.shape[0]))
    _cast_one(o, R, dirs, max_range, n_obs, okind, oc, orot, osz, obr, out, wd)
