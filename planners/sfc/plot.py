"""Planar slices of an SFC polytope (and of any star-shaped region) for matplotlib figures.

A slice is taken in the plane through ``origin`` spanned by the orthonormal world vectors
``e1``, ``e2`` (e.g. x and y for top-down at the drone's height). World frame, metres.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from planners.sfc.polytope import SafePolytope

__all__ = ["polytope_slice", "star_slice"]


def _plane_directions(e1: np.ndarray, e2: np.ndarray, n: int) -> np.ndarray:
    t = np.linspace(0.0, 2.0 * np.pi, n)
    return (
        np.cos(t)[:, None] * np.asarray(e1, float)[None]
        + np.sin(t)[:, None] * np.asarray(e2, float)[None]
    )


def polytope_slice(
    poly: SafePolytope, origin: np.ndarray, e1: np.ndarray, e2: np.ndarray, n: int = 720
) -> np.ndarray:
    """(n, 2) outline, in plane coordinates (m along e1, e2 from origin), of the polytope's
    slice; origin must lie inside the polytope (the drone does)."""
    o = np.asarray(origin, dtype=float)
    u = _plane_directions(e1, e2, n)
    rate = u @ poly.A.T  # (n, k): how fast each face comes closer along u
    room = poly.b - poly.A @ o  # (k,) slack at the origin
    with np.errstate(divide="ignore"):
        t = np.where(rate > 1e-12, room[None] / rate, np.inf).min(axis=1)
    t = np.where(np.isfinite(t), t, np.nan)
    return t[:, None] * np.stack([u @ e1, u @ e2], axis=1)


def star_slice(
    radius: Callable[[np.ndarray], np.ndarray], e1: np.ndarray, e2: np.ndarray, n: int = 720
) -> np.ndarray:
    """(n, 2) outline of a star-shaped region {d : |d| <= radius(d / |d|)} about its centre
    (e.g. `SHRegion.radius`, unit directions (n, 3) -> m), in plane coordinates."""
    u = _plane_directions(e1, e2, n)
    r = np.maximum(np.asarray(radius(u), dtype=float).reshape(-1), 0.0)
    return r[:, None] * np.stack([u @ e1, u @ e2], axis=1)
