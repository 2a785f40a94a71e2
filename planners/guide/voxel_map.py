"""A world-frame voxel occupancy map of what the lidar has seen, bounded by the flight volume.

The grid covers the axis-aligned flight volume `[lo, hi]` (world frame, m) in cubic cells of
`resolution` m; cell (i, j, k) spans `lo + resolution * [i, i+1) x [j, j+1) x [k, k+1)`, so its
memory is fixed by the volume (about 120k cells, 120 kB, for a 16 x 12 x 4 m volume at 0.2 m)
however long the episode. Lidar hits mark cells occupied; hits outside the volume are dropped.
Cells never hit are unknown and count as free (the guide path plans through them).

With `carve=True` the rays also carve free space: every cell a ray passes through short of
its hit (or of max range) loses one count, a hit gains `hit_weight`, and a cell is occupied
while its count is positive (counts clipped to [0, max_count]). That lets the map forget an
obstacle that moved away; static scenes do not need it, and it costs a pass over the rays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["VoxelMap", "VoxelMapConfig"]


@dataclass(frozen=True)
class VoxelMapConfig:
    """Voxel-map settings.

    resolution: cell edge (m), in [0.05, 0.5] (the issue asks for 0.1 to 0.2).
    carve: rays clear the cells they cross (see the module docstring).
    hit_weight, max_count: count added per hit, and the count's ceiling (with carve).
    carve_range: carve at most this far along a ray (m); the lidar's far rays are sparse.
    """

    resolution: float = 0.2
    carve: bool = False
    hit_weight: int = 3
    max_count: int = 12
    carve_range: float = 4.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.resolution) and 0.05 <= self.resolution <= 0.5):
            raise ValueError(f"resolution must be in [0.05, 0.5] m, got {self.resolution!r}")
        for name in ("hit_weight", "max_count"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if not (np.isfinite(self.carve_range) and self.carve_range > 0):
            raise ValueError(f"carve_range must be > 0 m, got {self.carve_range!r}")


class VoxelMap:
    """Occupancy counts over the flight volume (world frame, m); see the module docstring.

    `occupied` is the (nx, ny, nz) bool grid; `update` adds one scan; `reset` forgets all.
    """

    def __init__(self, lo, hi, config: VoxelMapConfig | None = None) -> None:
        self.config = VoxelMapConfig() if config is None else config
        lo = np.asarray(lo, dtype=float).reshape(3)
        hi = np.asarray(hi, dtype=float).reshape(3)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
            raise ValueError(f"need finite bounds with hi > lo, got lo={lo}, hi={hi}")
        res = self.config.resolution
        self.lo, self.hi = lo, hi
        self.shape = tuple(int(n) for n in np.maximum(np.ceil((hi - lo) / res - 1e-9), 1))
        self.counts = np.zeros(self.shape, dtype=np.int16)
        self.n_updates = 0

    @property
    def resolution(self) -> float:
        return self.config.resolution

    @property
    def occupied(self) -> np.ndarray:
        """(nx, ny, nz) bool: cells currently counted occupied."""
        return self.counts > 0

    def reset(self) -> None:
        """Forget every scan (call at episode start)."""
        self.counts[...] = 0
        self.n_updates = 0

    def same_volume(self, lo, hi) -> bool:
        """True when `[lo, hi]` (m) is the volume this map covers."""
        return bool(np.allclose(lo, self.lo) and np.allclose(hi, self.hi))

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) int cell indices of world points (m), clipped into the grid."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        ijk = np.floor((p - self.lo) / self.resolution).astype(np.int64)
        return np.clip(ijk, 0, np.asarray(self.shape) - 1)

    def centers(self, ijk: np.ndarray) -> np.ndarray:
        """(n, 3) world centres (m) of cells (n, 3)."""
        return self.lo + (np.asarray(ijk, dtype=float) + 0.5) * self.resolution

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: world points (m) inside the mapped volume."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return np.all((p >= self.lo) & (p < self.hi), axis=1)

    def update(self, origin: np.ndarray, points: np.ndarray, hits: np.ndarray) -> int:
        """Add one scan; returns how many cells turned occupied.

        origin: (3,) sensor position (world, m). points: (n, 3) ray end points (world, m);
        hits: (n,) bool, True where the ray hit something (others end at max range).
        Non-finite points are ignored.
        """
        o = np.asarray(origin, dtype=float).reshape(3)
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        h = np.asarray(hits, dtype=bool).reshape(-1) & np.all(np.isfinite(p), axis=1)
        before = self.counts > 0
        cfg = self.config
        if cfg.carve:
            self._carve(o, p[np.all(np.isfinite(p), axis=1)])
        hit = p[h]
        hit = hit[self.inside(hit)]
        if hit.shape[0]:
            ijk = self.cell_of(hit)
            flat = np.unique(np.ravel_multi_index(ijk.T, self.shape))
            c = self.counts.reshape(-1)
            weight = cfg.hit_weight if cfg.carve else 1
            c[flat] = np.minimum(c[flat].astype(np.int32) + weight, cfg.max_count)
        self.n_updates += 1
        return int(np.count_nonzero((self.counts > 0) & ~before))

    def _carve(self, origin: np.ndarray, ends: np.ndarray) -> None:
        """One count off every cell strictly before each ray's end (within carve_range)."""
        res = self.resolution
        d = ends - origin
        length = np.linalg.norm(d, axis=1)
        keep = length > 1e-9
        d, length = d[keep], length[keep]
        u = d / length[:, None]
        reach = np.minimum(length - res, self.config.carve_range)  # stop a cell short
        n_s = int(np.ceil(self.config.carve_range / (0.5 * res)))
        s = (np.arange(n_s) + 0.5) * 0.5 * res  # half-cell steps along every ray
        pts = origin + s[None, :, None] * u[:, None, :]
        pts = pts[s[None, :] < reach[:, None]]
        pts = pts[self.inside(pts)]
        if pts.shape[0] == 0:
            return
        flat = np.unique(np.ravel_multi_index(self.cell_of(pts).T, self.shape))
        c = self.counts.reshape(-1)
        c[flat] = np.maximum(c[flat] - 1, 0)
