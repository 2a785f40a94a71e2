"""Drawing the baselines' ellipsoids on matplotlib axes (top-down slices at a height).

The constraint binds at the drone's height, so a top-down view shows each inflated
ellipsoid's horizontal slice at that height z (world frame, m): for E the shape matrix
and c the centre, the slice {(x, y) : (p - c)' E (p - c) <= 1, p_z = z} is the ellipse
with centre c_xy + s, s = -E_xy^-1 E_xy,z (z - c_z), and shape E_xy / (1 - (z - c_z)^2 /
Sigma_zz), Sigma = E^-1 (empty where |z - c_z| >= sqrt(Sigma_zz)).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from planners.ellipsoid.geometry import Ellipsoid

__all__ = ["ellipse_slice", "draw_ellipsoid_slices"]

FILL = "#f5b97a"  # light orange, as in the paper's first figure


def ellipse_slice(e: Ellipsoid, z: float, n: int = 90) -> np.ndarray | None:
    """(n, 2) outline (x, y) of the ellipsoid's slice at height z (m), or None if it misses."""
    E = e.shape_matrix
    dz = float(z) - e.center[2]
    sigma_zz = float(np.linalg.inv(E)[2, 2])
    rhs = 1.0 - dz * dz / sigma_zz
    if rhs <= 0:
        return None
    Exy = E[:2, :2]
    shift = -np.linalg.solve(Exy, E[:2, 2] * dz)
    L = np.linalg.cholesky(Exy / rhs)  # Exy / rhs = L L'
    t = np.linspace(0.0, 2 * np.pi, n)
    circle = np.stack([np.cos(t), np.sin(t)], 1)
    return e.center[:2] + shift + np.linalg.solve(L.T, circle.T).T


def draw_ellipsoid_slices(ax, ellipsoids: Iterable[Ellipsoid], z: float, **style) -> int:
    """Fill each ellipsoid's slice at height z on `ax` (x, y axes); returns how many."""
    from matplotlib.patches import Polygon

    kw = {"facecolor": FILL, "edgecolor": "#d9822b", "alpha": 0.45, "linewidth": 0.8}
    kw.update(style)
    n = 0
    for e in ellipsoids:
        outline = ellipse_slice(e, z)
        if outline is not None:
            ax.add_patch(Polygon(outline, closed=True, **kw))
            n += 1
    return n
