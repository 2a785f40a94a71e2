"""Point sets and quadrature on the unit sphere (body-centred, world-aligned axes, z up)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["fibonacci_sphere", "gauss_sphere_quadrature", "angular_spacing"]


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` near-uniform unit vectors ``(n, 3)`` on the Fibonacci (golden-angle) spiral.

    Heights ``z_k = 1 - (2k + 1)/n`` (equal-area bands), azimuth steps of the golden angle.
    Mean nearest-neighbour spacing is about ``sqrt(4 pi / n)`` rad (6.4 deg for 1000).
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    k = np.arange(n, dtype=np.float64)
    z = 1.0 - (2.0 * k + 1.0) / n
    rho = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = k * (math.pi * (3.0 - math.sqrt(5.0)))
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def gauss_sphere_quadrature(n_theta: int, n_phi: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre (in ``cos theta``) x uniform-``phi`` product rule on the sphere.

    Exact for spherical polynomials of degree ``<= min(2 n_theta - 1, n_phi - 1)``, so for
    products ``Y_j Y_k`` up to degree ``L`` use ``n_theta >= L + 1`` and ``n_phi >= 2L + 1``.

    Returns:
        ``(directions (n_theta * n_phi, 3), weights (n_theta * n_phi,))``, weights sum to 4 pi.
    """
    if n_theta < 1 or n_phi < 1:
        raise ValueError(f"need n_theta, n_phi >= 1, got {n_theta}, {n_phi}")
    zt, wt = np.polynomial.legendre.leggauss(n_theta)
    ph = 2.0 * math.pi * np.arange(n_phi) / n_phi
    z = np.repeat(zt, n_phi)
    p = np.tile(ph, n_theta)
    rho = np.sqrt(1.0 - z * z)
    dirs = np.stack([rho * np.cos(p), rho * np.sin(p), z], axis=1)
    w = np.repeat(wt, n_phi) * (2.0 * math.pi / n_phi)
    return dirs, w


def angular_spacing(directions: np.ndarray, k: int = 1) -> np.ndarray:
    """Local angular spacing (rad) of a direction set: angle to the ``k``-th nearest neighbour.

    For a lidar pattern this is the gap an obstacle can hide in between neighbouring rays.
    Uses a KD-tree over the unit vectors (chord distance), ``O(n log n)``.
    """
    from scipy.spatial import cKDTree

    u = np.asarray(directions, dtype=np.float64)
    if u.shape[0] <= k:
        return np.full(u.shape[0], math.pi)
    dist, _ = cKDTree(u).query(u, k=k + 1)
    chord = np.clip(dist[:, k], 0.0, 2.0)
    return 2.0 * np.arcsin(chord / 2.0)
