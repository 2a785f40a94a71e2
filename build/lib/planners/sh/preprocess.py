"""Point-cloud preprocessing: radius of concern, geometric erosion, angular-resolution margin.

Frame: body-centred (agent at the origin), world-aligned axes; metres.

The free distance for the agent *centre* along a unit direction ``u`` is the first point where
the ray enters a ball of radius ``r_agent`` around any measured point ``p``:

    f(u) = min_p ( u.p - sqrt(r^2 - (|p|^2 - (u.p)^2)) )  over p whose ball the ray meets,

capped at ``R - r_agent`` (``R`` the radius of concern). This is *geometric* erosion. The
paper's *radial* erosion ``|p_u| - r`` (subtract the radius along the ray's own hit) is
optimistic at grazing incidence: a wall seen at a shallow angle is nearer to the ray than the
ray's own hit says. Only points within angular radius ``asin(r / |p|)`` of ``u`` can matter,
so the pairs are found with a KD-tree over unit vectors (chord metric), fully vectorised.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "radius_of_concern",
    "split_cloud",
    "erode_geometric",
    "erode_radial",
    "DirectionIndex",
]


def radius_of_concern(v_max: float = 2.0, horizon: float = 2.0, agent_radius: float = 0.2) -> float:
    """``R = v_max * T + r_agent`` (m): how far the agent's hull can reach within the horizon."""
    if v_max <= 0 or horizon <= 0 or agent_radius < 0:
        raise ValueError(f"need v_max, horizon > 0, agent_radius >= 0; got {v_max, horizon}")
    return float(v_max * horizon + agent_radius)


def split_cloud(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(n, 3)`` cloud -> ``(unit directions (k, 3), ranges (k,), valid mask (n,))``.

    Rows with a non-finite coordinate or zero length are invalid and dropped.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    rng = np.linalg.norm(p, axis=1)
    valid = np.isfinite(rng) & (rng > 0.0)
    rv = rng[valid]
    return p[valid] / rv[:, None], rv, valid


class DirectionIndex:
    """KD-tree over a fixed set of query unit vectors, built once per lidar pattern."""

    def __init__(self, directions: np.ndarray) -> None:
        self.directions = np.ascontiguousarray(directions, dtype=np.float64)
        self.tree = cKDTree(self.directions)

    def __len__(self) -> int:
        return self.directions.shape[0]


def erode_geometric(
    query: np.ndarray | DirectionIndex,
    obstacle_dirs: np.ndarray,
    obstacle_ranges: np.ndarray,
    agent_radius: float,
    cap: float,
) -> np.ndarray:
    """Geometric free distance (m) of the agent centre along each query direction.

    Args:
        query: ``(m, 3)`` unit vectors, or a prebuilt :class:`DirectionIndex`.
        obstacle_dirs, obstacle_ranges: measured hits as unit vectors ``(k, 3)`` and ranges
            ``(k,)``; hits at or beyond ``cap + agent_radius`` cannot matter and are skipped.
        agent_radius: ``r >= 0`` (m).
        cap: free distance where nothing is in the way (``R - r``).

    Returns:
        ``(m,)`` free distances ``<= cap``; negative where the agent already overlaps a point
        (``|p| <= r``: the origin is inside that point's ball, so every ray starts blocked).
        The angular filter keeps only points in front of the ray, so elsewhere ``f > 0``.
    """
    index = query if isinstance(query, DirectionIndex) else DirectionIndex(query)
    out = np.full(len(index), float(cap))
    r = float(agent_radius)
    near = obstacle_ranges < cap + r
    if not near.any():
        return out
    pd, pr = obstacle_dirs[near], obstacle_ranges[near]
    if r == 0.0:
        # Zero radius: only the ray's own hit; match query directions that coincide.
        d, i = index.tree.query(pd, k=1)
        hit = d < 1e-12
        np.minimum.at(out, i[hit], pr[hit])
        return out
    sin_a = np.clip(r / pr, 0.0, 1.0)
    alpha = np.where(pr > r, np.arcsin(sin_a), math.pi)
    wide = alpha > _DENSE_CONE
    if wide.any():
        # A wide cone (a hit near or inside the agent's ball) meets a large share of all
        # query directions: a dense product beats a KD-tree query that returns long lists.
        _erode_dense(index.directions, pd[wide] * pr[wide, None], r, out)
        pd, pr, alpha = pd[~wide], pr[~wide], alpha[~wide]
        if pd.shape[0] == 0:
            return out
    chord = 2.0 * np.sin(alpha / 2.0) + 1e-12
    lists = index.tree.query_ball_point(pd, chord, return_sorted=False)
    counts = np.fromiter(map(len, lists), dtype=np.intp, count=len(lists))
    if counts.sum() == 0:
        return out
    qi = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.intp, count=int(counts.sum()))
    pi = np.repeat(np.arange(pd.shape[0]), counts)
    p = pd[pi] * pr[pi, None]
    along = np.einsum("ij,ij->i", index.directions[qi], p)
    perp2 = pr[pi] ** 2 - along**2
    disc = r * r - perp2
    meets = disc >= 0.0
    t = along[meets] - np.sqrt(disc[meets])
    np.minimum.at(out, qi[meets], t)
    return out


# Cone half-angle (rad) above which a hit is eroded densely against every query direction:
# such a cone covers (1 - cos a) / 2 > 15% of the sphere.
_DENSE_CONE = math.pi / 4
# Query-by-point pairs per dense block (bounds the temporary arrays to a few MB).
_DENSE_BLOCK = 1 << 18


def _erode_dense(directions: np.ndarray, points: np.ndarray, r: float, out: np.ndarray) -> None:
    """``out = min(out, first entry of each query ray into each point's r-ball)``, in place.

    ``directions (m, 3)`` unit query vectors, ``points (k, 3)`` hits (m). Exact, as the sparse
    path of :func:`erode_geometric`: a ray that misses a ball, or a ball behind the ray
    (``u.p <= 0`` with the origin outside it), does not constrain that ray.
    """
    step = max(1, _DENSE_BLOCK // max(1, directions.shape[0]))
    for s in range(0, points.shape[0], step):
        p = points[s : s + step]
        along = directions @ p.T  # (m, b)
        p2 = np.einsum("ij,ij->i", p, p)
        disc = r * r - p2[None, :] + along * along
        inside = p2 <= r * r
        # Outside a ball, the KD-tree cone only admits points in front of the ray.
        meets = (disc >= 0.0) & ((along > 0.0) | inside[None, :])
        t = np.where(meets, along - np.sqrt(np.maximum(disc, 0.0)), np.inf)
        np.minimum(out, t.min(axis=1), out=out)


def erode_radial(ranges: np.ndarray, agent_radius: float, cap: float) -> np.ndarray:
    """The paper's radial erosion ``min(range, R) - r`` per ray (optimistic; for comparison)."""
    return np.minimum(np.asarray(ranges, dtype=np.float64) - agent_radius, cap)


def angular_margin(free: np.ndarray, spacing: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """Subtract the chord an obstacle can hide between neighbouring rays: ``f - scale * f * delta``.

    ``spacing`` is the local angular ray spacing ``delta`` (rad, see
    :func:`planners.sh.sampling.angular_spacing`). Never increases the free distance.
    """
    return free - scale * np.maximum(free, 0.0) * spacing


class NeighbourTable:
    """Pairs (obstacle direction j, query direction i) within ``alpha_max`` rad, built once.

    For a *fixed* lidar pattern (obstacle directions) and *fixed* query directions, the pairs
    a ray can meet are known in advance; each scan then only picks, per hit ``j``, the prefix
    of its angle-sorted neighbours inside ``asin(r / |p_j|)``, with no KD-tree query and no
    Python lists. Hits closer than ``r / sin(alpha_max)`` (wider cones) go through
    :func:`erode_geometric`. Same result as :func:`erode_geometric` (see :meth:`erode`).
    """

    def __init__(
        self, query: np.ndarray | DirectionIndex, obstacle_dirs: np.ndarray, alpha_max: float
    ) -> None:
        if not 0.0 < alpha_max < math.pi / 2:
            raise ValueError(f"alpha_max must be in (0, pi/2) rad, got {alpha_max}")
        self.index = query if isinstance(query, DirectionIndex) else DirectionIndex(query)
        self.obstacle_dirs = np.ascontiguousarray(obstacle_dirs, dtype=np.float64)
        self.alpha_max = float(alpha_max)
        k = self.obstacle_dirs.shape[0]
        chord = 2.0 * math.sin(alpha_max / 2.0)
        lists = self.index.tree.query_ball_point(self.obstacle_dirs, chord, return_sorted=False)
        counts = np.fromiter(map(len, lists), dtype=np.intp, count=k)
        qi = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.intp, count=counts.sum())
        pj = np.repeat(np.arange(k), counts)
        cos = np.einsum("ij,ij->i", self.index.directions[qi], self.obstacle_dirs[pj])
        ang = np.arccos(np.clip(cos, -1.0, 1.0))
        order = np.lexsort((ang, pj))
        self.query_of = qi[order]
        self.cos = cos[order]
        # Monotone key (obstacle, angle): a prefix search per obstacle is one searchsorted.
        self._key = pj[order] * 4.0 + ang[order]
        self._start = np.concatenate([[0], np.cumsum(counts)])

    def erode(self, ranges: np.ndarray, agent_radius: float, cap: float) -> np.ndarray:
        """Geometric free distances ``(m,)`` at the query directions for hits ``ranges (k,)``
        along the table's obstacle directions; as ``erode_geometric(query, dirs, ranges, ...)``."""
        r = float(agent_radius)
        rg = np.asarray(ranges, dtype=np.float64)
        out = np.full(len(self.index), float(cap))
        near = np.flatnonzero(rg < cap + r)
        if near.size == 0:
            return out
        pr = rg[near]
        with np.errstate(invalid="ignore", divide="ignore"):
            alpha = np.where(pr > r, np.arcsin(np.clip(r / pr, 0.0, 1.0)), math.pi)
        wide = alpha > self.alpha_max
        if r == 0.0 or wide.all():
            return erode_geometric(self.index, self.obstacle_dirs, rg, r, cap)
        j, pr, alpha = near[~wide], pr[~wide], alpha[~wide]
        starts = self._start[j]
        ends = np.searchsorted(self._key, j * 4.0 + alpha, side="right")
        counts = ends - starts
        total = int(counts.sum())
        if total:
            offsets = np.repeat(starts - (np.cumsum(counts) - counts), counts)
            idx = offsets + np.arange(total)
            prj = np.repeat(pr, counts)
            along = self.cos[idx] * prj
            disc = np.maximum(r * r - prj * prj + along * along, 0.0)
            np.minimum.at(out, self.query_of[idx], along - np.sqrt(disc))
        if wide.any():
            w = near[wide]
            out = np.minimum(out, erode_geometric(self.index, self.obstacle_dirs[w], rg[w], r, cap))
        return out
