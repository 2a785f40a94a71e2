"""Exact, vectorised ray casting against the scenario primitives (no PyBullet).

`PrimitiveRaycaster(obstacles).cast(origin, directions, max_range)` returns, for rays from
one world-frame `origin` along unit `directions` (n, 3), the distance (m) to the first
surface of any obstacle or of the floor (the plane z = 0, solid below), and `np.inf`
where nothing is hit within `max_range`. Each primitive gives the ray's entry/exit
interval in closed form (`Primitive.ray_batch`: slabs for boxes and cylinder caps, a
quadratic for spheres, cylinder and capsule sides), so the distances are exact to
floating-point rounding. This is the env's lidar (`sh_gym.sim.lidar`) and the one exact
caster of the project: it is pure numpy, so planners' tests may use it too.

An origin inside an obstacle (or below the floor) gives distance 0 on every ray that
starts inside it: the sensor is buried, which the env treats as a collision anyway.
PyBullet's `rayTestBatch` instead ignores a shape that contains the ray's start.

Cost: obstacles whose bounding ball lies beyond `max_range` are skipped; for the others,
only the rays inside the cone that the bounding ball subtends at the origin are tested
(one (n, m) matrix product decides; a primitive may narrow it further, e.g. vertical
cylinders also need a heading within the wedge their axis circle subtends), so the
work scales with the rays that can hit.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sh_gym.scenarios.primitives import PRIMITIVES, RayBatch, check_primitive
from sh_gym.scenarios.types import Obstacle


class PrimitiveRaycaster:
    """Exact ray caster for a fixed set of obstacles (at the poses given) and the floor.

    Build one per set of poses (cheap: a few arrays); `cast` is fully vectorised.
    """

    def __init__(self, obstacles: Sequence[Obstacle], floor: bool = True) -> None:
        self.floor = bool(floor)
        groups: dict[type, list] = {}
        for o in obstacles:
            groups.setdefault(type(o), []).append(o)
        for cls in groups:
            check_primitive(groups[cls][0])
        self.n_obstacles = len(obstacles)
        # registry order, so the packing does not depend on the obstacles' order
        self._batches: list[RayBatch] = [
            cls.ray_batch(groups[cls]) for cls in PRIMITIVES.values() if cls in groups
        ]
        if self._batches:
            self._centers = np.concatenate([b.centers for b in self._batches], axis=0)
            self._radii = np.concatenate([b.radii for b in self._batches])
        else:
            self._centers, self._radii = np.zeros((0, 3)), np.zeros(0)
        self._slices, start = [], 0
        for b in self._batches:
            self._slices.append(slice(start, start + len(b.radii)))
            start += len(b.radii)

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
        for batch, sl in zip(self._batches, self._slices, strict=True):
            extra = batch.refine(rel[sl], dirs)
            if extra is not None:
                mask[sl] &= extra
        return mask

    def _cast_obstacles(self, o, dirs, dT, max_range, out) -> None:
        mask = self._candidates(o, dirs, max_range)
        n = len(dirs)
        for batch, sl in zip(self._batches, self._slices, strict=True):
            flat = np.flatnonzero(mask[sl])  # rows of one primitive type are contiguous
            if len(flat) == 0:
                continue
            oi = flat // n
            ri = flat - oi * n
            np.minimum.at(out, ri, batch.intersect(o, dT, ri, oi))


def cast_rays(
    obstacles: Sequence[Obstacle], origin, directions, max_range: float = np.inf, floor: bool = True
) -> np.ndarray:
    """One-shot `PrimitiveRaycaster(obstacles, floor).cast(origin, directions, max_range)`."""
    return PrimitiveRaycaster(obstacles, floor=floor).cast(origin, directions, max_range)
