"""Safety certificate for a fitted region against a dense obstacle cloud (beyond the paper).

The fit constrains ``r_SH`` only at the measured directions and the sphere points. The
certificate checks the region on a dense set of directions against the *true* obstacles,
given as a dense surface cloud: along each direction ``u`` the agent centre is clear up to
``f(u)``, the first entry into any obstacle point inflated by the agent radius (the same
geometric formula as the erosion, uncapped). The violation is the radial penetration
``r_SH(u) - f(u)`` (m): how far along the ray the region reaches into an inflated obstacle.
Frame: body-centred, world-aligned axes; metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planners.sh.preprocess import DirectionIndex, erode_geometric, split_cloud
from planners.sh.region import SHRegion
from planners.sh.sampling import fibonacci_sphere

__all__ = ["Certificate", "certify", "voxel_thin"]

_INDEX_CACHE: dict[int, DirectionIndex] = {}


@dataclass(frozen=True)
class Certificate:
    """Result of :func:`certify`.

    Attributes:
        worst_violation: ``max_u (r_SH(u) - f(u))`` over the dense directions (m); ``<= 0``
            means safe on that set (its magnitude is then the smallest radial clearance);
            ``-inf`` when no inflated obstacle is within 1 m of the region's reach.
        worst_direction: unit vector ``(3,)`` where it occurs.
        violating_fraction: fraction of dense directions with violation ``> tol``.
        n_directions: number of dense directions checked.
        tol: tolerance used for the fraction (m).
    """

    worst_violation: float
    worst_direction: np.ndarray
    violating_fraction: float
    n_directions: int
    tol: float

    @property
    def safe(self) -> bool:
        """True iff no dense direction violates by more than ``tol``."""
        return self.worst_violation <= self.tol


def certify(
    region: SHRegion,
    obstacle_points: np.ndarray,
    agent_radius: float,
    n_directions: int = 20000,
    tol: float = 1e-6,
) -> Certificate:
    """Check ``region`` against a dense obstacle cloud ``(k, 3)`` (body-centred, metres).

    ``n_directions`` Fibonacci directions (about ``sqrt(4 pi / n)`` rad apart: 1.4 deg for
    20000) stand in for "every direction"; obstacle clouds should be dense enough that
    ``agent_radius`` balls around their points cover the surfaces.
    """
    if n_directions not in _INDEX_CACHE:
        _INDEX_CACHE[n_directions] = DirectionIndex(fibonacci_sphere(n_directions))
    index = _INDEX_CACHE[n_directions]
    r_sh = region.radius(index.directions)
    dirs, ranges, _ = split_cloud(obstacle_points)
    # Obstacles beyond max(r_SH) + 1 m cannot be reached; nearer ones give the clearance.
    reach = float(max(np.max(r_sh), 0.0)) + 1.0
    free = erode_geometric(index, dirs, ranges, agent_radius, cap=reach)
    viol = np.where(free < reach, r_sh - free, -np.inf)
    k = int(np.argmax(viol))
    return Certificate(
        worst_violation=float(viol[k]),
        worst_direction=index.directions[k].copy(),
        violating_fraction=float(np.mean(viol > tol)),
        n_directions=n_directions,
        tol=tol,
    )


def voxel_thin(points: np.ndarray, voxel: float = 0.02) -> np.ndarray:
    """One point (the first) per cubic voxel of side ``voxel`` (m) of ``points (k, 3)``.

    A dense ray-cast cloud is angularly uniform, so surfaces near the sensor get far more
    points than the certificate needs (and :func:`certify`'s erosion pays for every one
    with a wide cone). Thinned to ``voxel`` spacing, balls of the agent radius ``r`` around
    the kept points still cover the surface up to a sag of about
    ``r - sqrt(r^2 - 3 voxel^2 / 4)`` (0.6 mm for r = 0.25 m, voxel = 2 cm).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        return pts
    keys = np.floor(pts / voxel).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return pts[np.sort(first)]
