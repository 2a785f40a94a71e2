"""Exact geometry of the obstacle primitives: signed distances and bounding volumes.

Units: metres. Frame: world, z up. All functions are vectorised over points and
take obstacles at the pose they are given (use `types.at_time` for moving ones).

Signed distance convention: positive outside, zero on the surface, negative inside
(minus the depth to the nearest surface). Exact for:

- `Box`: a box with half extents (hx, hy, hz), rotated by `yaw` about world z;
- `Cylinder`: a vertical cylinder of finite `height` (axis along world z), flat caps;
- `Sphere`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sh_gym.scenarios.types import Box, Cylinder, Obstacle, PathKind, Sphere


def _as_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {pts.shape}")
    return pts


def to_box_frame(box: Box, points: np.ndarray) -> np.ndarray:
    """Points (n, 3) in the box's frame: origin at its centre, axes rotated by its yaw."""
    rel = _as_points(points) - np.asarray(box.center)
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    out = np.empty_like(rel)
    out[:, 0] = c * rel[:, 0] + s * rel[:, 1]
    out[:, 1] = -s * rel[:, 0] + c * rel[:, 1]
    out[:, 2] = rel[:, 2]
    return out


def _sd_box(box: Box, pts: np.ndarray) -> np.ndarray:
    q = np.abs(to_box_frame(box, pts)) - np.asarray(box.half_extents)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def _sd_cylinder(cyl: Cylinder, pts: np.ndarray) -> np.ndarray:
    rel = pts - np.asarray(cyl.center)
    qr = np.hypot(rel[:, 0], rel[:, 1]) - cyl.radius
    qz = np.abs(rel[:, 2]) - 0.5 * cyl.height
    outside = np.hypot(np.maximum(qr, 0.0), np.maximum(qz, 0.0))
    inside = np.minimum(np.maximum(qr, qz), 0.0)
    return outside + inside


def _sd_sphere(sph: Sphere, pts: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pts - np.asarray(sph.center), axis=1) - sph.radius


def signed_distance(obstacle: Obstacle, points) -> np.ndarray:
    """Signed distance (n,) in metres from each point (n, 3) to the obstacle's surface.

    Negative inside. A single point of shape (3,) gives an array of shape (1,).
    """
    pts = _as_points(points)
    if isinstance(obstacle, Box):
        return _sd_box(obstacle, pts)
    if isinstance(obstacle, Cylinder):
        return _sd_cylinder(obstacle, pts)
    if isinstance(obstacle, Sphere):
        return _sd_sphere(obstacle, pts)
    raise TypeError(f"unknown obstacle type {type(obstacle).__name__}")


def min_signed_distance(obstacles: Sequence[Obstacle], points) -> np.ndarray:
    """Smallest signed distance (n,) from each point to any obstacle (inf if none)."""
    pts = _as_points(points)
    out = np.full(len(pts), np.inf)
    for ob in obstacles:
        np.minimum(out, signed_distance(ob, pts), out=out)
    return out


def bounding_radius(obstacle: Obstacle) -> float:
    """Radius (m) of the smallest ball about the obstacle's centre that contains it."""
    if isinstance(obstacle, Box):
        return float(np.linalg.norm(obstacle.half_extents))
    if isinstance(obstacle, Cylinder):
        return float(np.hypot(obstacle.radius, 0.5 * obstacle.height))
    if isinstance(obstacle, Sphere):
        return float(obstacle.radius)
    raise TypeError(f"unknown obstacle type {type(obstacle).__name__}")


def aabb(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned bounding box (lo, hi), each (3,), of the obstacle at its pose."""
    c = np.asarray(obstacle.center, dtype=float)
    if isinstance(obstacle, Box):
        hx, hy, hz = obstacle.half_extents
        cy, sy = abs(np.cos(obstacle.yaw)), abs(np.sin(obstacle.yaw))
        half = np.array([cy * hx + sy * hy, sy * hx + cy * hy, hz])
    elif isinstance(obstacle, Cylinder):
        half = np.array([obstacle.radius, obstacle.radius, 0.5 * obstacle.height])
    elif isinstance(obstacle, Sphere):
        half = np.full(3, obstacle.radius)
    else:
        raise TypeError(f"unknown obstacle type {type(obstacle).__name__}")
    return c - half, c + half


def path_offsets(obstacle: Obstacle, horizon: float = 60.0, n: int = 201) -> np.ndarray:
    """Displacements (n, 3) covering the obstacle's whole motion: a bounce's full segment
    [-extent, extent] along its velocity, or the first `horizon` s of a linear path.

    A static obstacle gives one zero row. Use with the translated-point identity
    `signed_distance(at_time(ob, t), p) == signed_distance(ob, p - offset(t))`.
    """
    m = obstacle.motion
    if m is None:
        return np.zeros((1, 3))
    v = np.asarray(m.velocity, dtype=float)
    speed = float(np.linalg.norm(v))
    if speed == 0.0:
        return np.zeros((1, 3))
    if m.kind is PathKind.BOUNCE:
        s = np.linspace(-m.extent, m.extent, n)
    else:
        s = np.linspace(0.0, speed * horizon, n)
    return s[:, None] * (v / speed)


def swept_signed_distance(obstacle: Obstacle, points, horizon: float = 60.0) -> np.ndarray:
    """Smallest signed distance (n,) from each point to the obstacle over its motion
    (see `path_offsets`; sampled every <= 2 extent / 200 m along the path)."""
    pts = _as_points(points)
    off = path_offsets(obstacle, horizon)
    shifted = (pts[:, None, :] - off[None, :, :]).reshape(-1, 3)
    return signed_distance(obstacle, shifted).reshape(len(pts), len(off)).min(axis=1)
