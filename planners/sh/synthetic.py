"""Synthetic lidar clouds for tests and benchmarks: spheres and axis-aligned boxes, exact ray casts
(by the env's own caster, `sh_gym.scenarios.raycast`).

Everything is body-centred (agent at the origin), world-aligned axes, metres. Rays that hit
nothing within ``max_range`` return the point at ``max_range`` (the no-hit convention of
:meth:`planners.sh.SHFreeSpace.fit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sh_gym.scenarios.primitives import Box, Sphere
from sh_gym.scenarios.raycast import PrimitiveRaycaster

__all__ = ["Clutter", "lidar_pattern", "obstacles", "random_clutter", "raycast", "surface_samples"]


@dataclass(frozen=True)
class Clutter:
    """Obstacles: spheres (centres (ns, 3), radii (ns,)), boxes (lo (nb, 3), hi (nb, 3))."""

    sphere_centres: np.ndarray
    sphere_radii: np.ndarray
    box_lo: np.ndarray
    box_hi: np.ndarray


def lidar_pattern(n_azimuth: int = 64, n_elevation: int = 16, fov_deg: float = 90.0) -> np.ndarray:
    """A spinning-lidar pattern: ``n_elevation`` rings evenly in ``[-fov/2, fov/2]``, ``(n, 3)``."""
    el = np.radians(np.linspace(-fov_deg / 2.0, fov_deg / 2.0, n_elevation))
    az = 2.0 * math.pi * np.arange(n_azimuth) / n_azimuth
    e, a = np.meshgrid(el, az, indexing="ij")
    e, a = e.ravel(), a.ravel()
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=1)


def random_clutter(
    rng: np.random.Generator,
    n_spheres: int = 6,
    n_boxes: int = 4,
    min_clearance: float = 0.5,
    extent: float = 4.0,
) -> Clutter:
    """Random spheres and boxes around the origin, each at least ``min_clearance`` m away."""
    c = rng.uniform(-extent, extent, (n_spheres, 3))
    rad = rng.uniform(0.2, 1.0, n_spheres)
    # Push spheres out so their surface is at least min_clearance from the origin.
    dist = np.linalg.norm(c, axis=1)
    need = rad + min_clearance
    scale = np.where(dist < need, need / np.maximum(dist, 1e-9), 1.0)
    c = c * scale[:, None]
    centre = rng.uniform(-extent, extent, (n_boxes, 3))
    half = rng.uniform(0.1, 1.2, (n_boxes, 3))
    lo, hi = centre - half, centre + half
    # Shift boxes that come too close along their largest-offset axis.
    for _ in range(4):
        gap = np.linalg.norm(np.maximum(np.maximum(lo, -hi), 0.0), axis=1)
        bad = gap < min_clearance
        if not bad.any():
            break
        axis = np.argmax(np.abs(centre), axis=1)
        sgn = np.sign(centre[np.arange(n_boxes), axis])
        sgn[sgn == 0] = 1.0
        shift = np.zeros_like(centre)
        shift[np.arange(n_boxes), axis] = sgn * (min_clearance + 0.1)
        lo = lo + shift * bad[:, None]
        hi = hi + shift * bad[:, None]
        centre = (lo + hi) / 2.0
    return Clutter(c, rad, lo, hi)


def obstacles(clutter: Clutter) -> tuple:
    """The clutter as scenario primitives (`sh_gym.scenarios` Sphere and Box), body frame."""
    spheres = [
        Sphere(tuple(c), float(r))
        for c, r in zip(clutter.sphere_centres, clutter.sphere_radii, strict=True)
    ]
    boxes = [
        Box(tuple(0.5 * (lo + hi)), tuple(0.5 * (hi - lo)))
        for lo, hi in zip(clutter.box_lo, clutter.box_hi, strict=True)
    ]
    return tuple(spheres + boxes)


def raycast(clutter: Clutter, directions: np.ndarray, max_range: float) -> np.ndarray:
    """First-hit distance along each unit direction, capped at ``max_range``; ``(n,)`` metres.

    The project's one exact caster (`sh_gym.scenarios.raycast`), from the origin, no floor.
    """
    u = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    t = PrimitiveRaycaster(obstacles(clutter), floor=False).cast(np.zeros(3), u, max_range)
    return np.minimum(t, float(max_range))


def surface_samples(
    clutter: Clutter, rng: np.random.Generator, spacing: float = 0.03
) -> np.ndarray:
    """Dense points on every obstacle surface (about one per ``spacing**2`` m^2), ``(k, 3)``."""
    pts = []
    for c, r in zip(clutter.sphere_centres, clutter.sphere_radii, strict=True):
        n = max(16, int(4.0 * math.pi * r * r / spacing**2))
        v = rng.normal(size=(n, 3))
        pts.append(c + r * v / np.linalg.norm(v, axis=1, keepdims=True))
    for lo, hi in zip(clutter.box_lo, clutter.box_hi, strict=True):
        size = hi - lo
        for ax in range(3):
            o1, o2 = [a for a in range(3) if a != ax]
            n = max(16, int(size[o1] * size[o2] / spacing**2))
            for face in (lo[ax], hi[ax]):
                p = np.empty((n, 3))
                p[:, ax] = face
                p[:, o1] = rng.uniform(lo[o1], hi[o1], n)
                p[:, o2] = rng.uniform(lo[o2], hi[o2], n)
                pts.append(p)
    return np.concatenate(pts, axis=0) if pts else np.zeros((0, 3))
