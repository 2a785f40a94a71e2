"""Exact, vectorised ray casting against the scenario primitives (no PyBullet).

`PrimitiveRaycaster(obstacles).cast(origin, directions, max_range)` returns, for rays from
one world-frame `origin` along unit `directions` (n, 3), the distance (m) to the first
surface of any obstacle (boxes with yaw, vertical finite cylinders, spheres) or of the
floor (the plane z = 0, solid below), and `np.inf` where nothing is hit within
`max_range`. Every shape gives the ray's entry/exit interval in closed form (slabs for
boxes and cylinder caps, a quadratic for spheres and cylinder sides), so the distances
are exact to floating-point rounding.

An origin inside an obstacle (or below the floor) gives distance 0 on every ray that
starts inside it: the sensor is buried, which the env treats as a collision anyway.
PyBullet's `rayTestBatch` instead ignores a shape that contains the ray's start.

Cost: obstacles whose bounding ball lies beyond `max_range` are skipped; for the others,
only the rays inside the cone that the bounding ball subtends at the origin are tested
(one (n, m) matrix product decides; vertical cylinders also need a heading within the
wedge their axis circle subtends), so the work scales with the rays that can hit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sh_gym.scenarios.geometry import bounding_radius
from sh_gym.scenarios.types import Box, Cylinder, Obstacle, Sphere

_MIN_A = 1e-18  # floor on a ray's squared horizontal length (vertical rays vs cylinders)


def _hit(t_near: np.ndarray, t_far: np.ndarray, ok: np.ndarray | None = None) -> np.ndarray:
    """Entry distance where the interval [t_near, t_far] is non-empty and ahead, else inf."""
    hit = (t_near <= t_far) & (t_far >= 0.0)
    if ok is not None:
        hit &= ok
    return np.where(hit, np.maximum(t_near, 0.0), np.inf)


class PrimitiveRaycaster:
    """Exact ray caster for a fixed set of obstacles (at the poses given) and the floor.

    Build one per set of poses (cheap: a few arrays); `cast` is fully vectorised.
    """

    def __init__(self, obstacles: Sequence[Obstacle], floor: bool = True) -> None:
        self.floor = bool(floor)
        boxes = [o for o in obstacles if isinstance(o, Box)]
        cyls = [o for o in obstacles if isinstance(o, Cylinder)]
        sphs = [o for o in obstacles if isinstance(o, Sphere)]
        if len(boxes) + len(cyls) + len(sphs) != len(obstacles):
            bad = next(o for o in obstacles if not isinstance(o, (Box, Cylinder, Sphere)))
            raise TypeError(f"unknown obstacle type {type(bad).__name__}")
        self.n_obstacles = len(obstacles)
        self.box_c = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
        self.box_h = np.array([b.half_extents for b in boxes], dtype=float).reshape(-1, 3)
        yaw = np.array([b.yaw for b in boxes], dtype=float)
        self.box_cos, self.box_sin = np.cos(yaw), np.sin(yaw)
        self.cyl_c = np.array([c.center for c in cyls], dtype=float).reshape(-1, 3)
        self.cyl_r = np.array([c.radius for c in cyls], dtype=float)
        self.cyl_hh = np.array([0.5 * c.height for c in cyls], dtype=float)
        self.sph_c = np.array([s.center for s in sphs], dtype=float).reshape(-1, 3)
        self.sph_r = np.array([s.radius for s in sphs], dtype=float)
        ordered = boxes + cyls + sphs
        self._centers = np.concatenate([self.box_c, self.cyl_c, self.sph_c], axis=0)
        self._radii = np.array([bounding_radius(o) for o in ordered], dtype=float)
        nb, nc = len(boxes), len(cyls)
        self._slices = (slice(0, nb), slice(nb, nb + nc), slice(nb + nc, len(ordered)))

    def cast(self, origin, directions, max_range: float = np.inf) -> np.ndarray:
        """Distances (n,) in metres along unit `directions` (n, 3, world) from `origin` (3,).

        `np.inf` where no surface is within `max_range`.
        """
        o = np.asarray(origin, dtype=float).reshape(3)
        dirs = np.asarray(directions, dtype=float)
        n = len(dirs)
        out = np.full(n, np.inf)
        dT = np.ascontiguousarray(dirs.T)  # (3, n): one contiguous array per component
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if self.floor:
                if o[2] <= 0.0:
                    out[:] = 0.0
                    return out
                down = dT[2] < 0.0
                out[down] = o[2] / -dT[2][down]
            if self.n_obstacles:
                self._cast_obstacles(o, dirs, dT, max_range, out)
        out[out > max_range] = np.inf
        return out

    def _candidates(self, o: np.ndarray, dirs: np.ndarray, max_range: float) -> np.ndarray:
        """(m, n) mask of obstacle/ray pairs whose bounding ball the ray meets within range."""
        rel = self._centers - o
        dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        r = self._radii
        inside = dist <= r
        safe_dist = np.where(inside, 1.0, dist)
        # a ray meets the ball iff its angle to the centre is <= asin(r / dist)
        cos_half = np.sqrt(np.clip(1.0 - (r / safe_dist) ** 2, 0.0, 1.0)) - 1e-9
        cos_half[inside] = -2.0  # origin inside the ball: every ray
        cos_half[dist - r > max_range] = 2.0  # beyond range: none
        mask = (rel / safe_dist[:, None]) @ dirs.T >= cos_half[:, None]
        sl = self._slices[1]
        if sl.stop > sl.start:
            mask[sl] &= self._cylinder_azimuth_mask(rel[sl], dirs)
        return mask

    def _cylinder_azimuth_mask(self, rel: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(m_cyl, n) mask: the ray's horizontal heading points within asin(r / d_xy) of
        the axis (a necessary condition to meet a vertical cylinder from outside it)."""
        hxy = dirs[:, :2]
        norm = np.sqrt(np.einsum("ij,ij->i", hxy, hxy))
        h = hxy / np.where(norm > 0.0, norm, 1.0)[:, None]  # vertical rays: (0, 0)
        dxy = np.sqrt(np.einsum("ij,ij->i", rel[:, :2], rel[:, :2]))
        r = self.cyl_r
        inside = dxy <= r
        safe = np.where(inside, 1.0, dxy)
        cos_half = np.sqrt(np.clip(1.0 - (r / safe) ** 2, 0.0, 1.0)) - 1e-9
        cos_half[inside] = -2.0
        return (rel[:, :2] / safe[:, None]) @ h.T >= cos_half[:, None]

    def _cast_obstacles(self, o, dirs, dT, max_range, out) -> None:
        mask = self._candidates(o, dirs, max_range)
        n = len(dirs)
        for kind, sl in enumerate(self._slices):
            if sl.stop == sl.start:
                continue
            flat = np.flatnonzero(mask[sl])  # rows of one kind are contiguous
            if len(flat) == 0:
                continue
            oi = flat // n
            ri = flat - oi * n
            if kind == 0:
                t = self._boxes(o, dT, ri, oi)
            elif kind == 1:
                t = self._cylinders(o, dT, ri, oi)
            else:
                t = self._spheres(o, dT, ri, oi)
            np.minimum.at(out, ri, t)

    def _boxes(self, o, dT, ri, oi) -> np.ndarray:
        # per obstacle: origin in the box frame; per pair: direction rotated by -yaw
        rel = o - self.box_c
        c, s = self.box_cos, self.box_sin
        local = (c * rel[:, 0] + s * rel[:, 1], c * rel[:, 1] - s * rel[:, 0], rel[:, 2])
        dx, dy = dT[0][ri], dT[1][ri]
        cp, sp = c[oi], s[oi]
        dl = (cp * dx + sp * dy, cp * dy - sp * dx, dT[2][ri])
        t_near = t_far = None
        for k in range(3):
            h = self.box_h[:, k]
            inv = 1.0 / dl[k]
            t1 = (-h - local[k])[oi] * inv
            t2 = (h - local[k])[oi] * inv
            lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
            t_near = lo if t_near is None else np.maximum(t_near, lo)
            t_far = hi if t_far is None else np.minimum(t_far, hi)
        return _hit(t_near, t_far)

    def _cylinders(self, o, dT, ri, oi) -> np.ndarray:
        rel = o - self.cyl_c
        cc = (rel[:, 0] ** 2 + rel[:, 1] ** 2 - self.cyl_r**2)[oi]
        dx, dy, dz = dT[0][ri], dT[1][ri], dT[2][ri]
        a = np.maximum(dx * dx + dy * dy, _MIN_A)
        b = rel[oi, 0] * dx + rel[oi, 1] * dy
        disc = b * b - a * cc
        sq = np.sqrt(disc)  # nan where disc < 0: no hit (masked by `ok`)
        inv_a = 1.0 / a
        inv_z = 1.0 / dz
        z1 = (-self.cyl_hh - rel[:, 2])[oi] * inv_z
        z2 = (self.cyl_hh - rel[:, 2])[oi] * inv_z
        t_near = np.maximum((-b - sq) * inv_a, np.minimum(z1, z2))
        t_far = np.minimum((sq - b) * inv_a, np.maximum(z1, z2))
        return _hit(t_near, t_far, disc >= 0.0)

    def _spheres(self, o, dT, ri, oi) -> np.ndarray:
        rel = o - self.sph_c
        cc = (np.einsum("ij,ij->i", rel, rel) - self.sph_r**2)[oi]
        b = rel[oi, 0] * dT[0][ri] + rel[oi, 1] * dT[1][ri] + rel[oi, 2] * dT[2][ri]
        disc = b * b - cc
        sq = np.sqrt(disc)
        return _hit(-b - sq, sq - b, disc >= 0.0)


def cast_rays(
    obstacles: Sequence[Obstacle], origin, directions, max_range: float = np.inf, floor: bool = True
) -> np.ndarray:
    """One-shot `PrimitiveRaycaster(obstacles, floor).cast(origin, directions, max_range)`."""
    return PrimitiveRaycaster(obstacles, floor=floor).cast(origin, directions, max_range)
