"""Exact geometry of the obstacle primitives: signed distances and bounding volumes.

Units: metres. Frame: world, z up. All functions are vectorised over points and
take obstacles at the pose they are given (use `types.at_time` for moving ones).
Each primitive computes its own geometry (`sh_gym.scenarios.primitives`); these
functions are the stable entry points that work for every registered one.

Signed distance convention: positive outside, zero on the surface, negative inside
(minus the depth to the nearest surface). Exact for every primitive.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sh_gym.scenarios.primitives import Box, check_primitive
from sh_gym.scenarios.primitives._base import as_points as _as_points
from sh_gym.scenarios.types import Obstacle, PathKind


def to_box_frame(box: Box, points: np.ndarray) -> np.ndarray:
    """Points (n, 3) in the box's frame: origin at its centre, axes rotated by its yaw."""
    return box.to_local(points)


def signed_distance(obstacle: Obstacle, points) -> np.ndarray:
    """Signed distance (n,) in metres from each point (n, 3) to the obstacle's surface.

    Negative inside. A single point of shape (3,) gives an array of shape (1,).
    """
    check_primitive(obstacle)
    return obstacle.signed_distance(_as_points(points))


def min_signed_distance(obstacles: Sequence[Obstacle], points) -> np.ndarray:
    """Smallest signed distance (n,) from each point to any obstacle (inf if none)."""
    pts = _as_points(points)
    out = np.full(len(pts), np.inf)
    for ob in obstacles:
        np.minimum(out, signed_distance(ob, pts), out=out)
    return out


def bounding_radius(obstacle: Obstacle) -> float:
    """Radius (m) of the smallest ball about the obstacle's centre that contains it."""
    check_primitive(obstacle)
    return obstacle.bounding_radius()


def aabb(obstacle: Obstacle) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned bounding box (lo, hi), each (3,), of the obstacle at its pose."""
    check_primitive(obstacle)
    c = np.asarray(obstacle.center, dtype=float)
    half = obstacle.aabb_half_extents()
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


def path_box(obstacle: Obstacle, horizon: float = 60.0) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (lo, hi), each (3,) in m, of the displacements `path_offsets` covers
    (its end points, without sampling the path); zeros for a static obstacle."""
    m = obstacle.motion
    zero = np.zeros(3)
    if m is None:
        return zero, zero
    v = np.asarray(m.velocity, dtype=float)
    speed = float(np.linalg.norm(v))
    if speed == 0.0:
        return zero, zero
    u = v / speed
    a, b = (
        (-m.extent * u, m.extent * u) if m.kind is PathKind.BOUNCE else (zero, speed * horizon * u)
    )
    return np.minimum(a, b), np.maximum(a, b)


def swept_signed_distance(obstacle: Obstacle, points, horizon: float = 60.0) -> np.ndarray:
    """Smallest signed distance (n,) from each point to the obstacle over its motion
    (see `path_offsets`; sampled every <= 2 extent / 200 m along the path)."""
    pts = _as_points(points)
    off = path_offsets(obstacle, horizon)
    shifted = (pts[:, None, :] - off[None, :, :]).reshape(-1, 3)
    return signed_distance(obstacle, shifted).reshape(len(pts), len(off)).min(axis=1)
