"""Quaternion helpers shared by the batched kernels (numba). Quaternions are x, y, z, w."""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def quat_to_matrix(q, R):
    """Row-major body->world rotation (9,) of quaternion q (x, y, z, w), as Bullet computes it."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    R[0], R[1], R[2] = 1.0 - (yy + zz), xy - wz, xz + wy
    R[3], R[4], R[5] = xy + wz, 1.0 - (xx + zz), yz - wx
    R[6], R[7], R[8] = xz - wy, yz + wx, 1.0 - (xx + yy)
