"""Exact distance between the drone's collision shape and the scenario primitives (numba).

The drone's collision shape is the one `sh_gym.sim.world` gives PyBullet: a central box
plus four rotor-disk cylinders (axes along body z). Each part and each obstacle is a
convex *core* (box, cylinder, point, segment) grown by a *margin* (0 for boxes and
cylinders, the radius for spheres and capsules); the distance between two cores is found
by GJK (Gilbert, Johnson, Keerthi 1988) on their support functions, with the nearest
point of each simplex found by checking every face, and the margins are subtracted.
The result is the Euclidean distance to about 1e-8 m where the shapes are apart, and 0
where box/cylinder cores overlap (sphere and capsule margins give the true depth when
only the margin overlaps).

Shape arrays (world frame, metres): `kind` (an int code: BOX, CYLINDER, SPHERE,
CAPSULE), centre (3,), rotation (9,) row-major body->world, `size` (3,): box half extents; cylinder
(radius, half height, 0); sphere (radius, 0, 0); capsule (radius, half length, 0).

Contact rule: PyBullet's `getContactPoints` for the drone is non-empty exactly when a part
penetrates an obstacle or the floor (a negative distance; measured in
tests/batched/test_collision.py), so `drone_contact` reports distance <= 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sh_gym.batched import params as P
from sh_gym.batched.quat import quat_to_matrix

BOX, CYLINDER, SPHERE, CAPSULE = 0, 1, 2, 3
_MAX_ITER = 64


@njit(cache=True, inline="always")
def _support(kind, c, R, s, dx, dy, dz):
    """Support point of a shape core in direction d (world)."""
    if kind == BOX:
        lx = R[0] * dx + R[3] * dy + R[6] * dz
        ly = R[1] * dx + R[4] * dy + R[7] * dz
        lz = R[2] * dx + R[5] * dy + R[8] * dz
        px = s[0] if lx >= 0.0 else -s[0]
        py = s[1] if ly >= 0.0 else -s[1]
        pz = s[2] if lz >= 0.0 else -s[2]
        return (
            c[0] + R[0] * px + R[1] * py + R[2] * pz,
            c[1] + R[3] * px + R[4] * py + R[5] * pz,
            c[2] + R[6] * px + R[7] * py + R[8] * pz,
        )
    if kind == SPHERE:
        return c[0], c[1], c[2]
    ax, ay, az = R[2], R[5], R[8]  # the shape's local z axis in world
    d_a = dx * ax + dy * ay + dz * az
    hh = s[1] if d_a >= 0.0 else -s[1]
    px, py, pz = c[0] + hh * ax, c[1] + hh * ay, c[2] + hh * az
    if kind == CYLINDER:
        rx, ry, rz = dx - d_a * ax, dy - d_a * ay, dz - d_a * az
        n = math.sqrt(rx * rx + ry * ry + rz * rz)
        if n > 1e-15:
            k = s[0] / n
            px, py, pz = px + k * rx, py + k * ry, pz + k * rz
    return px, py, pz


@njit(cache=True, inline="always")
def margin(kind, s):
    """Margin (m) of a shape: its radius for spheres and capsules, else 0."""
    return s[0] if kind == SPHERE or kind == CAPSULE else 0.0


@njit(cache=True)
def _nearest_on_simplex(W, n, idx, e, g, h, r, mu):
    """Nearest point to the origin on the hull of W[:n]; W is reduced to the face holding it.

    Returns (x, y, z, n_new); n_new == 4 means the origin lies inside the tetrahedron.
    idx (4,), e, g, h (3, 3), r, mu (3,) are scratch.
    """
    best = np.inf
    bx = by = bz = 0.0
    best_mask = 0
    for mask in range(1, 1 << n):
        k = 0
        for j in range(n):
            if mask & (1 << j):
                idx[k] = j
                k += 1
        o0, o1, o2 = W[idx[0], 0], W[idx[0], 1], W[idx[0], 2]
        if k == 1:
            px, py, pz = o0, o1, o2
        elif k == 2:
            ex, ey, ez = W[idx[1], 0] - o0, W[idx[1], 1] - o1, W[idx[1], 2] - o2
            ee = ex * ex + ey * ey + ez * ez
            if ee < 1e-30:
                continue
            t = -(o0 * ex + o1 * ey + o2 * ez) / ee
            if t < 0.0 or t > 1.0:
                continue
            px, py, pz = o0 + t * ex, o1 + t * ey, o2 + t * ez
        else:
            # solve G mu = -E^T w0 with E = [w_j - w0]
            for a in range(k - 1):
                for b in range(3):
                    e[a, b] = W[idx[a + 1], b] - W[idx[0], b]
            m = k - 1
            for a in range(m):
                r[a] = -(e[a, 0] * o0 + e[a, 1] * o1 + e[a, 2] * o2)
                for b in range(m):
                    g[a, b] = e[a, 0] * e[b, 0] + e[a, 1] * e[b, 1] + e[a, 2] * e[b, 2]
            if m == 2:
                det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
                scale = g[0, 0] * g[1, 1]
                if abs(det) <= 1e-12 * scale or scale == 0.0:
                    continue
                mu[0] = (r[0] * g[1, 1] - g[0, 1] * r[1]) / det
                mu[1] = (g[0, 0] * r[1] - r[0] * g[1, 0]) / det
            else:
                det = (
                    g[0, 0] * (g[1, 1] * g[2, 2] - g[1, 2] * g[2, 1])
                    - g[0, 1] * (g[1, 0] * g[2, 2] - g[1, 2] * g[2, 0])
                    + g[0, 2] * (g[1, 0] * g[2, 1] - g[1, 1] * g[2, 0])
                )
                scale = g[0, 0] * g[1, 1] * g[2, 2]
                if abs(det) <= 1e-12 * scale or scale == 0.0:
                    continue
                for a in range(3):
                    h[:, :] = g
                    for b in range(3):
                        h[b, a] = r[b]
                    mu[a] = (
                        h[0, 0] * (h[1, 1] * h[2, 2] - h[1, 2] * h[2, 1])
                        - h[0, 1] * (h[1, 0] * h[2, 2] - h[1, 2] * h[2, 0])
                        + h[0, 2] * (h[1, 0] * h[2, 1] - h[1, 1] * h[2, 0])
                    ) / det
            lam0 = 1.0
            ok = True
            for a in range(m):
                if mu[a] < 0.0:
                    ok = False
                lam0 -= mu[a]
            if not ok or lam0 < 0.0:
                continue
            px, py, pz = o0, o1, o2
            for a in range(m):
                px += mu[a] * e[a, 0]
                py += mu[a] * e[a, 1]
                pz += mu[a] * e[a, 2]
            if k == 4:
                return 0.0, 0.0, 0.0, 4
        d = px * px + py * py + pz * pz
        if d < best:
            best, bx, by, bz, best_mask = d, px, py, pz, mask
    k = 0
    for j in range(n):
        if best_mask & (1 << j):
            for b in range(3):
                W[k, b] = W[j, b]
            k += 1
    return bx, by, bz, k


@njit(cache=True)
def core_distance(ka, ca, Ra, sa, kb, cb, Rb, sb, bound=np.inf):
    """Distance (m, >= 0) between the cores of shapes a and b (0 where they overlap).

    Stops early, returning a lower bound above `bound`, once the distance is known to
    exceed `bound` (a separating plane that far out has been found).
    """
    W = np.empty((4, 3))
    idx = np.empty(4, np.int64)
    e, g, h = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    r, mu = np.empty(3), np.empty(3)
    ax, ay, az = _support(ka, ca, Ra, sa, 1.0, 0.0, 0.0)
    bx, by, bz = _support(kb, cb, Rb, sb, -1.0, 0.0, 0.0)
    vx, vy, vz = ax - bx, ay - by, az - bz
    W[0, 0], W[0, 1], W[0, 2] = vx, vy, vz
    n = 1
    for _ in range(_MAX_ITER):
        vv = vx * vx + vy * vy + vz * vz
        if vv < 1e-24:
            return 0.0
        ax, ay, az = _support(ka, ca, Ra, sa, -vx, -vy, -vz)
        bx, by, bz = _support(kb, cb, Rb, sb, vx, vy, vz)
        wx, wy, wz = ax - bx, ay - by, az - bz
        vw = vx * wx + vy * wy + vz * wz
        if vw > 0.0 and vw * vw > bound * bound * vv:
            return vw / math.sqrt(vv)  # the plane through w normal to v separates by more
        if vv - vw <= 1e-12 + 1e-9 * vv:
            break
        dup = False
        for j in range(n):
            if W[j, 0] == wx and W[j, 1] == wy and W[j, 2] == wz:
                dup = True
        if dup:
            break
        W[n, 0], W[n, 1], W[n, 2] = wx, wy, wz
        n += 1
        vx, vy, vz, n = _nearest_on_simplex(W, n, idx, e, g, h, r, mu)
        if n == 4:
            return 0.0
    return math.sqrt(vx * vx + vy * vy + vz * vz)


@njit(cache=True)
def signed_distance(kind, c, R, s, px, py, pz):
    """Signed distance (m) from point p (world) to a shape (its core grown by its margin)."""
    dx, dy, dz = px - c[0], py - c[1], pz - c[2]
    lx = R[0] * dx + R[3] * dy + R[6] * dz
    ly = R[1] * dx + R[4] * dy + R[7] * dz
    lz = R[2] * dx + R[5] * dy + R[8] * dz
    if kind == BOX:
        qx, qy, qz = abs(lx) - s[0], abs(ly) - s[1], abs(lz) - s[2]
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)
    if kind == CYLINDER:
        qr = math.hypot(lx, ly) - s[0]
        qz = abs(lz) - s[1]
        return math.hypot(max(qr, 0.0), max(qz, 0.0)) + min(max(qr, qz), 0.0)
    if kind == SPHERE:
        return math.sqrt(lx * lx + ly * ly + lz * lz) - s[0]
    z = lz - min(max(lz, -s[1]), s[1])  # capsule: distance to the axis segment
    return math.sqrt(lx * lx + ly * ly + z * z) - s[0]


@njit(cache=True)
def drone_parts(pos, R, prm, rotors, kinds, centres, sizes):
    """Fill the 5 parts of the drone's collision shape at pose (pos, R) into the arrays."""
    kinds[0] = BOX
    for b in range(3):
        centres[0, b] = pos[b]
    sizes[0, 0], sizes[0, 1], sizes[0, 2] = prm[P.BODY_HX], prm[P.BODY_HY], prm[P.BODY_HZ]
    h = prm[P.DISK_H]
    for j in range(4):
        x, y = rotors[j, 0], rotors[j, 1]
        kinds[j + 1] = CYLINDER
        centres[j + 1, 0] = pos[0] + R[0] * x + R[1] * y + R[2] * h
        centres[j + 1, 1] = pos[1] + R[3] * x + R[4] * y + R[5] * h
        centres[j + 1, 2] = pos[2] + R[6] * x + R[7] * y + R[8] * h
        sizes[j + 1, 0], sizes[j + 1, 1], sizes[j + 1, 2] = prm[P.PROP_R], prm[P.DISK_HH], 0.0


@njit(cache=True)
def drone_obstacle_distance(pos, R, prm, rotors, ok, oc, orot, osz, bound=np.inf):
    """Distance (m) from the drone's collision shape at (pos, R) to one obstacle.

    Exact up to `bound`: a distance above `bound` may come back as any value > `bound`.
    """
    kinds = np.empty(5, np.int64)
    centres = np.empty((5, 3))
    sizes = np.empty((5, 3))
    drone_parts(pos, R, prm, rotors, kinds, centres, sizes)
    best = np.inf
    mb = margin(ok, osz)
    for j in range(5):
        lim = min(best, bound) + mb
        d = core_distance(kinds[j], centres[j], R, sizes[j], ok, oc, orot, osz, lim) - mb
        if d < best:
            best = d
    return best


@njit(cache=True)
def floor_penetrates(pos, R, prm, rotors):
    """Whether any part of the drone's collision shape is below the floor z = 0."""
    low = pos[2] - (
        abs(R[6]) * prm[P.BODY_HX] + abs(R[7]) * prm[P.BODY_HY] + abs(R[8]) * prm[P.BODY_HZ]
    )
    if low < 0.0:
        return True
    az = R[8]
    reach = abs(az) * prm[P.DISK_HH] + prm[P.PROP_R] * math.sqrt(max(0.0, 1.0 - az * az))
    h = prm[P.DISK_H]
    for j in range(4):
        cz = pos[2] + R[6] * rotors[j, 0] + R[7] * rotors[j, 1] + R[8] * h
        if cz - reach < 0.0:
            return True
    return False


@njit(cache=True)
def drone_contact(pos, R, prm, rotors, n_obs, okind, oc, orot, osz, obr):
    """Whether the drone's collision shape penetrates the floor, or comes within
    `prm[CONTACT_MARGIN]` m (0 by default: penetrates) of any obstacle.

    Obstacles farther than the shape's enclosing ball (centre distance minus bounding
    radius, then the exact distance of the centre) are skipped before GJK.
    """
    if floor_penetrates(pos, R, prm, rotors):
        return True
    cm = prm[P.CONTACT_MARGIN]
    reach = prm[P.SHAPE_R] + cm
    for m in range(n_obs):
        dx, dy, dz = oc[m, 0] - pos[0], oc[m, 1] - pos[1], oc[m, 2] - pos[2]
        if math.sqrt(dx * dx + dy * dy + dz * dz) - obr[m] - reach > 0.0:
            continue
        if signed_distance(okind[m], oc[m], orot[m], osz[m], pos[0], pos[1], pos[2]) > reach:
            continue
        d = drone_obstacle_distance(pos, R, prm, rotors, okind[m], oc[m], orot[m], osz[m], cm)
        if d <= cm:
            return True
    return False


@njit(cache=True)
def drone_clearance(pos, R, prm, rotors, n_obs, okind, oc, orot, osz, obr):
    """Distance (m) from the drone's collision shape to the nearest obstacle (floor excluded).

    `inf` with no obstacles. The exact distance of the drone's centre to each obstacle
    bounds the shape's distance from above, and that minus the enclosing ball's radius
    from below; GJK measures only the obstacles the bounds cannot rule out.
    """
    if n_obs == 0:
        return np.inf
    sd = np.empty(n_obs)
    best = np.inf
    for m in range(n_obs):
        sd[m] = signed_distance(okind[m], oc[m], orot[m], osz[m], pos[0], pos[1], pos[2])
        best = min(best, sd[m])
    reach = prm[P.SHAPE_R]
    for m in range(n_obs):
        if sd[m] - reach > best:
            continue
        d = drone_obstacle_distance(pos, R, prm, rotors, okind[m], oc[m], orot[m], osz[m], best)
        if d < best:
            best = d
    return best


@njit(cache=True, parallel=True)
def clearance_worlds(pos, quat, prm, rotors, active, n_obs, okind, oc, orot, osz, obr, out):
    """`drone_clearance` (m) of every active world into out (N,)."""
    for i in prange(pos.shape[0]):
        if active[i]:
            out[i] = _clearance_q(
                pos[i], quat[i], prm, rotors, n_obs[i], okind[i], oc[i], orot[i], osz[i], obr[i]
            )


@njit(cache=True)
def _clearance_q(pos, q, prm, rotors, n_obs, okind, oc, orot, osz, obr):
    R = np.empty(9)
    quat_to_matrix(q, R)
    return drone_clearance(pos, R, prm, rotors, n_obs, okind, oc, orot, osz, obr)
