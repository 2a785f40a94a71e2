"""A 3D lidar mounted at the drone's centre of mass, with two ray-casting backends.

Frames: ray directions are fixed unit vectors in the body frame (x forward, y left,
z up); `scan` takes the sensor origin in the world frame and the body-to-world rotation.
Units: metres.

Output: `ranges` (n,) float32 in metres, one per fixed direction. A ray that hits
nothing within `max_range`, or is dropped, returns exactly `np.float32(max_range)`;
`scan(..., return_hits=True)` also returns the boolean hit mask, so a hit at max range
is still distinguishable. Hits closer than `min_range` read `min_range` (the sensor's
blind zone reports "something very close", never "free").

Noise (only when enabled, so a noiseless lidar consumes no randomness): Gaussian with
`noise_std` added to hits, then clipped to [min_range, max_range]; then each ray is
dropped with probability `dropout`. Both are drawn from the `rng` passed in (the env's
`np_random`), one draw of size n each per scan, so scans are reproducible per seed.

Backends: `PRIMITIVES` (default) is the exact numpy caster of `sh_gym.scenarios.raycast` on
the scenario's primitives; `PYBULLET` calls `client.rayTestBatch` (any mesh) in chunks
of at most 16,383 rays (PyBullet's cap) and ignores the drone's own body. Note that
Bullet's default ray-vs-convex algorithm is approximate: its hits on curved shapes lie up
to about 1 mm outside the exact surface (see tests/test_raycast.py).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sh_gym.contract import LidarSpec
from sh_gym.scenarios.types import Obstacle
from sh_gym.sim.raycast import PrimitiveRaycaster

MAX_RAYS_PER_BATCH = 16383  # PyBullet's hard cap on rays per rayTestBatch call
_EXCLUDE_RETRIES = 2  # re-casts past the excluded body
_EXCLUDE_STEP = 2e-3  # m, past the excluded body's bounding box (> Bullet's 1 mm tolerance)


class Pattern(str, enum.Enum):
    """Ray pattern. FIBONACCI: `n_rays` near-uniform over the whole sphere. SPINNING:
    `n_vertical` rings x `n_horizontal` azimuths over `fov_vertical`, row-major
    (ranges.reshape(n_vertical, n_horizontal) is a range image, bottom row first)."""

    FIBONACCI = "fibonacci"
    SPINNING = "spinning"


class Backend(str, enum.Enum):
    """How rays are cast: PRIMITIVES = exact numpy caster; PYBULLET = rayTestBatch."""

    PRIMITIVES = "primitives"
    PYBULLET = "pybullet"


@dataclass(frozen=True)
class LidarConfig:
    """Lidar settings (metres, radians).

    pattern: Pattern (FIBONACCI full sphere by default).
    n_rays: number of rays of the FIBONACCI pattern.
    n_horizontal, n_vertical, fov_vertical: SPINNING pattern (azimuths, rings, total
        vertical field of view centred on the horizon, rad in (0, pi]).
    max_range, min_range: range limits (m), 0 < min_range < max_range.
    noise_std: Gaussian range noise (m) on hits, >= 0. dropout: per-ray drop probability.
    backend: Backend.PRIMITIVES (exact numpy) or Backend.PYBULLET (rayTestBatch).
    pybullet_threads: `numThreads` for rayTestBatch (1 = single core, 0 = Bullet decides).
    """

    pattern: Pattern = Pattern.FIBONACCI
    n_rays: int = 1024
    n_horizontal: int = 64
    n_vertical: int = 16
    fov_vertical: float = math.pi / 2
    max_range: float = 8.0
    min_range: float = 0.05
    noise_std: float = 0.0
    dropout: float = 0.0
    backend: Backend = Backend.PRIMITIVES
    pybullet_threads: int = 1

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "pattern", Pattern(self.pattern))
            object.__setattr__(self, "backend", Backend(self.backend))
        except ValueError as e:
            raise ValueError(f"LidarConfig: {e}") from None
        for name in ("n_rays", "n_horizontal", "n_vertical", "pybullet_threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f"LidarConfig.{name} must be an integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("n_rays", "n_horizontal", "n_vertical"):
            if getattr(self, name) < 1:
                raise ValueError(f"LidarConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.pybullet_threads < 0:
            raise ValueError(
                f"LidarConfig.pybullet_threads must be >= 0, got {self.pybullet_threads}"
            )
        for name in ("fov_vertical", "max_range", "min_range", "noise_std", "dropout"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"LidarConfig.{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not 0.0 < self.fov_vertical <= math.pi:
            raise ValueError(
                f"LidarConfig.fov_vertical must be in (0, pi], got {self.fov_vertical}"
            )
        if not 0.0 < self.min_range < self.max_range:
            raise ValueError(
                "LidarConfig needs 0 < min_range < max_range, "
                f"got {self.min_range}, {self.max_range}"
            )
        if self.noise_std < 0.0:
            raise ValueError(f"LidarConfig.noise_std must be >= 0, got {self.noise_std}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"LidarConfig.dropout must be in [0, 1), got {self.dropout}")

    @property
    def num_rays(self) -> int:
        """Number of rays of the configured pattern."""
        if self.pattern is Pattern.FIBONACCI:
            return self.n_rays
        return self.n_horizontal * self.n_vertical


def ray_directions(config: LidarConfig) -> np.ndarray:
    """Unit ray directions (n, 3) float64 in the body frame, fixed for a config."""
    if config.pattern is Pattern.FIBONACCI:
        n = config.n_rays
        i = np.arange(n) + 0.5
        z = 1.0 - 2.0 * i / n  # equal-area bands from top to bottom
        phi = i * math.pi * (3.0 - math.sqrt(5.0))  # golden angle
        r = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
        d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    else:
        nv, nh = config.n_vertical, config.n_horizontal
        half = config.fov_vertical / 2
        elev = np.linspace(-half, half, nv) if nv > 1 else np.zeros(1)
        az = -math.pi + 2.0 * math.pi * np.arange(nh) / nh
        el, a = np.meshgrid(elev, az, indexing="ij")
        d = np.stack([np.cos(el) * np.cos(a), np.cos(el) * np.sin(a), np.sin(el)], axis=-1)
        d = d.reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


class Lidar:
    """A lidar with fixed body-frame `directions` (read-only (n, 3) array)."""

    def __init__(self, config: LidarConfig | None = None) -> None:
        self.config = config if config is not None else LidarConfig()
        d = ray_directions(self.config)
        d.flags.writeable = False
        self.directions = d
        self._caster: PrimitiveRaycaster | None = None
        self._caster_key: tuple | None = None

    @property
    def n_rays(self) -> int:
        return len(self.directions)

    def spec(self) -> LidarSpec:
        """The plain-data description planners read (directions, max and min range)."""
        return LidarSpec(self.directions, self.config.max_range, self.config.min_range)

    def scan(
        self,
        origin,
        rotation,
        obstacles: Sequence[Obstacle],
        rng: np.random.Generator,
        client=None,
        exclude_body: int | None = None,
        return_hits: bool = False,
    ):
        """Ranges (n,) float32 (m) from `origin` (3,, world) with body->world `rotation` (3, 3).

        `obstacles` at their current poses (PRIMITIVES backend); `client` and
        `exclude_body` (the drone's body id) for the PYBULLET backend. With
        `return_hits=True` returns `(ranges, hits)`, `hits` a bool (n,) mask.
        """
        cfg = self.config
        origin = np.asarray(origin, dtype=float).reshape(3)
        world_dirs = self.directions @ np.asarray(rotation, dtype=float).T
        if cfg.backend is Backend.PRIMITIVES:
            dist = self._primitive_caster(obstacles).cast(origin, world_dirs, cfg.max_range)
        else:
            if client is None:
                raise ValueError("the PYBULLET lidar backend needs a physics client")
            dist = pybullet_cast(
                client, origin, world_dirs, cfg.max_range, exclude_body, cfg.pybullet_threads
            )
        hits = dist <= cfg.max_range
        ranges = np.where(hits, dist, cfg.max_range)
        if cfg.noise_std > 0.0:
            noise = rng.normal(0.0, cfg.noise_std, size=len(ranges))
            ranges = np.where(hits, ranges + noise, ranges)
        ranges = np.where(hits, np.clip(ranges, cfg.min_range, cfg.max_range), cfg.max_range)
        if cfg.dropout > 0.0:
            dropped = rng.random(len(ranges)) < cfg.dropout
            hits = hits & ~dropped
            ranges = np.where(dropped, cfg.max_range, ranges)
        ranges = ranges.astype(np.float32)
        return (ranges, hits) if return_hits else ranges

    def _primitive_caster(self, obstacles: Sequence[Obstacle]) -> PrimitiveRaycaster:
        """A caster for these poses, reused while they are unchanged (static scenes)."""
        if self._caster is not None and obstacles is self._caster_key:
            return self._caster  # the same (immutable) tuple as last scan
        key = tuple(obstacles)
        if self._caster is None or key != self._caster_key:
            self._caster = PrimitiveRaycaster(key, floor=True)
            self._caster_key = key
        return self._caster


def pybullet_cast(
    client,
    origin: np.ndarray,
    directions: np.ndarray,
    max_range: float,
    exclude_body: int | None = None,
    num_threads: int = 1,
) -> np.ndarray:
    """Distances (n,) along world `directions` via `client.rayTestBatch`; inf if no hit.

    Rays whose first hit is `exclude_body` are cast again from where they leave that
    body's bounding box (all links), so the drone never sees itself; a surface inside
    the drone's own bounding box is then missed, but that is a collision anyway. Rays
    that start inside a shape do not see it (Bullet's rule).
    """
    origin = np.asarray(origin, dtype=float)
    directions = np.asarray(directions, dtype=float)
    n = len(directions)
    dist = np.full(n, np.inf)
    start = np.zeros(n)  # distance along each ray where its current cast begins
    todo = np.arange(n)
    box = None
    for _ in range(_EXCLUDE_RETRIES + 1):
        frm = origin + start[todo, None] * directions[todo]
        to = origin + max_range * directions[todo]
        ids, frac = _ray_test_batch(client, frm, to, num_threads)
        t = start[todo] + frac * (max_range - start[todo])
        hit = ids >= 0
        own = hit & (ids == exclude_body) if exclude_body is not None else np.zeros_like(hit)
        good = hit & ~own
        dist[todo[good]] = t[good]
        if not own.any():
            break
        todo = todo[own]
        if box is None:
            box = _body_aabb(client, exclude_body)
        exit_t = _aabb_exit(origin, directions[todo], *box)
        start[todo] = np.maximum(t[own], exit_t) + _EXCLUDE_STEP
        todo = todo[start[todo] < max_range]
        if len(todo) == 0:
            break
    return dist


def _body_aabb(client, body: int) -> tuple[np.ndarray, np.ndarray]:
    """World AABB (lo, hi) over the base and every link of a body."""
    boxes = [client.getAABB(body, link) for link in range(-1, client.getNumJoints(body))]
    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return lo, hi


def _aabb_exit(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Distance along each ray at which it has left the box [lo, hi] (0 if never inside)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - origin) / dirs
        t2 = (hi - origin) / dirs
    t_far = np.nan_to_num(np.maximum(t1, t2), nan=np.inf).min(axis=1)
    return np.maximum(t_far, 0.0)


def _ray_test_batch(client, frm: np.ndarray, to: np.ndarray, num_threads: int):
    """Body ids and hit fractions of rays frm -> to, in chunks PyBullet accepts."""
    ids = np.empty(len(frm), dtype=np.int64)
    frac = np.empty(len(frm))
    for s in range(0, len(frm), MAX_RAYS_PER_BATCH):
        e = min(s + MAX_RAYS_PER_BATCH, len(frm))
        res = client.rayTestBatch(frm[s:e].tolist(), to[s:e].tolist(), numThreads=num_threads)
        ids[s:e] = [r[0] for r in res]
        frac[s:e] = [r[2] for r in res]
    return ids, frac
