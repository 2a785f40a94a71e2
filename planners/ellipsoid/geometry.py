"""Bounding ellipsoids of obstacles, inflated by the agent radius, and their polytopes.

An `Ellipsoid` is {x : (x - c)' R diag(a)^-2 R' (x - c) <= 1}: centre c (3,) m,
world frame; rotation R (3, 3) whose columns are the principal axes in world
coordinates; semi-axes a (3,) m.

Bounding ellipsoids (before inflation; then every semi-axis gets + r, the agent radius);
each primitive computes its own (`Primitive.bounding_ellipsoid` in
`sh_gym.scenarios.primitives`), as summarised here:

- Box, half extents h, yaw psi: semi-axes sqrt(3) h along the box axes, the
  ellipsoid through the 8 corners with the box's own axis ratios (sqrt(3)/2
  times the full side lengths, as in Lin, Zhu and Alonso-Mora, ICRA 2020).
- Vertical cylinder, radius rho, half height h: the smallest-volume ellipsoid of
  revolution about the cylinder's axis that contains it. Containment needs the
  rim, rho^2/a^2 + h^2/c^2 <= 1. The volume ~ a^2 c; with s = rho^2/a^2 on the
  boundary s + h^2/c^2 = 1, a^2 c = rho^2 h / (s sqrt(1 - s)), which is smallest
  where s sqrt(1 - s) is largest: s = 2/3. So a = sqrt(3/2) rho (both lateral
  axes) and c = sqrt(3) h. (Checked numerically in tests/ellipsoid.)
- Sphere, radius rho: the sphere itself.
- Capsule, radius rho, half length l: the smallest-volume spheroid about its axis that
  contains it (semi-axes from a closed form plus a 1-D search, `primitives/capsule.py`).

Inflation by the agent radius r, `Inflation`:

- AXES (the compared papers'): every semi-axis + r.
  Exact for spheres, and it keeps r of clearance off a box's face centres (the
  gap formula 2 r + w (sqrt(3) - 1)), but it is not an outer bound of the
  Minkowski sum with the ball: in oblique directions the support function falls
  short, measured here by up to 1.7 cm for boxes of 0.5, 0.5, 2.0 m half extents
  and 2.6 cm for NarrowGap's pillars (0.5, 0.5, 4.0 m; r = 0.2 m, towards the
  vertical edges) and up to 3.0 cm for the Forest trees (tests/ellipsoid pin these).
- MINKOWSKI (the planners' default, `EllipsoidSource.inflation`): the Kurzhanski outer
  ellipsoid of E + B(r), shape Q = (1 + 1/p) Q_E + (1 + p) r^2 I, which provably contains
  every point within r of the ellipsoid (so of the obstacle) for every p > 0. p is the
  volume-minimal one (`minkowski_parameter`): on NarrowGap's pillars it is within 1 cm of
  a + r on the thin axes, where the trace-minimal p = |a| / (sqrt(3) r) was 29 cm wider.
"""

from __future__ import annotations

import enum
import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from sh_gym.scenarios.primitives import Box, Cylinder, Sphere, check_primitive
from sh_gym.scenarios.primitives._base import yaw_matrix  # noqa: F401 (re-exported)
from sh_gym.scenarios.primitives.cylinder import CYLINDER_LATERAL, SQRT3  # noqa: F401


class Inflation(str, enum.Enum):
    """How the agent radius is added: AXES (a + r) or MINKOWSKI (outer bound); see above."""

    AXES = "axes"
    MINKOWSKI = "minkowski"


@functools.lru_cache(maxsize=4096)
def minkowski_parameter(semi_axes: tuple[float, float, float], r: float) -> float:
    """The p > 0 minimising the volume of the outer ellipsoid (1 + 1/p) a^2 + (1 + p) r^2
    of E(a) + B(r): the root of sum_i (r^2 - a_i^2 / p^2) / ((1 + 1/p) a_i^2 + (1 + p) r^2),
    found by bisection in log p (the sum grows with p, negative near 0, positive for large
    p). Cached: obstacle shapes repeat from step to step."""
    r2 = r * r

    def slope(p: float) -> float:
        return sum(
            (r2 - ai * ai / (p * p)) / ((1 + 1 / p) * ai * ai + (1 + p) * r2) for ai in semi_axes
        )

    lo, hi = -12.0, 12.0  # log p
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if slope(math.exp(mid)) < 0:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


@dataclass(frozen=True)
class Ellipsoid:
    """centre (3,) m (world), rotation (3, 3) (columns: principal axes), semi_axes (3,) m."""

    center: np.ndarray
    rotation: np.ndarray
    semi_axes: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float).reshape(3)
        R = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        a = np.asarray(self.semi_axes, dtype=float).reshape(3)
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(R)) and np.all(np.isfinite(a))):
            raise ValueError("Ellipsoid needs finite center, rotation and semi_axes")
        if np.any(a <= 0):
            raise ValueError(f"semi_axes must be positive, got {a}")
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-8):
            raise ValueError("rotation must be orthonormal")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "semi_axes", a)

    @property
    def omega_sqrt(self) -> np.ndarray:
        """Omega^{1/2} = diag(1/a) R' (3, 3): maps x - c to the unit-ball frame."""
        return self.rotation.T / self.semi_axes[:, None]

    @property
    def shape_matrix(self) -> np.ndarray:
        """E = R diag(a)^-2 R' (1/m^2): inside iff (x - c)' E (x - c) <= 1."""
        W = self.omega_sqrt
        return W.T @ W

    def level(self, points: np.ndarray) -> np.ndarray:
        """(x - c)' E (x - c) for points (n, 3); < 1 inside, 1 on the surface."""
        d = (np.asarray(points, dtype=float).reshape(-1, 3) - self.center) @ self.omega_sqrt.T
        return np.einsum("ij,ij->i", d, d)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: points on or inside the surface."""
        return self.level(points) <= 1.0

    def radial_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each point to the surface along the ray from the centre.

        Positive outside, negative inside; a cheap ranking distance (it is at least
        the Euclidean distance to the surface outside).
        """
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        q = np.sqrt(np.maximum(self.level(pts), 1e-300))
        return np.linalg.norm(pts - self.center, axis=1) * (1.0 - 1.0 / q)

    def inflated(self, r: float, inflation: Inflation | str = "axes") -> Ellipsoid:
        """The ellipsoid grown by the agent radius r (m), see `Inflation`."""
        r, a = float(r), self.semi_axes
        if r < 0:
            raise ValueError(f"agent radius must be >= 0 m, got {r}")
        if Inflation(inflation) is Inflation.AXES or r == 0.0:
            return Ellipsoid(self.center, self.rotation, a + r)
        p = minkowski_parameter(tuple(float(x) for x in a), r)
        return Ellipsoid(self.center, self.rotation, np.sqrt((1 + 1 / p) * a**2 + (1 + p) * r**2))

    def surface_points(self, n: int = 24) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, z) grids (n, n) on the surface, world frame (for plotting)."""
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
        s = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
        w = (s * self.semi_axes) @ self.rotation.T + self.center
        return w[..., 0], w[..., 1], w[..., 2]


def box_ellipsoid(
    center, half_extents, yaw: float = 0.0, agent_radius: float = 0.0, inflation="axes"
) -> Ellipsoid:
    """Ellipsoid through the corners of a yawed box (semi-axes sqrt(3) h), then inflated."""
    return _inflate(Box(center, half_extents, yaw), agent_radius, inflation)


def cylinder_ellipsoid(
    center, radius: float, height: float, agent_radius: float = 0.0, inflation="axes"
) -> Ellipsoid:
    """Smallest ellipsoid of revolution around a vertical cylinder, then inflated."""
    return _inflate(Cylinder(center, radius, height), agent_radius, inflation)


def sphere_ellipsoid(center, radius: float, agent_radius: float = 0.0) -> Ellipsoid:
    """The sphere itself, radius + agent_radius (exact for either inflation)."""
    return _inflate(Sphere(center, radius), agent_radius, "axes")


def _inflate(obstacle, agent_radius: float, inflation) -> Ellipsoid:
    axes = obstacle.bounding_ellipsoid()
    # an exact ellipsoid (a sphere) grows exactly by adding r to every semi-axis
    mode = Inflation.AXES if axes.exact else inflation
    return Ellipsoid(obstacle.center, axes.rotation, axes.semi_axes).inflated(agent_radius, mode)


def bounding_ellipsoid(obstacle, agent_radius: float = 0.0, inflation="axes") -> Ellipsoid:
    """Inflated bounding ellipsoid of any `sh_gym.scenarios` obstacle primitive (each
    primitive's `bounding_ellipsoid`, see `sh_gym.scenarios.primitives`).

    Uses the obstacle's `center` as given: pass `at_time(obstacle, t)` for a moving one.
    """
    try:
        check_primitive(obstacle)
    except TypeError as e:
        raise ValueError(f"no bounding ellipsoid: {e}") from None
    return _inflate(obstacle, agent_radius, inflation)


def fit_box(points: np.ndarray, min_half_extent: float = 0.05) -> tuple:
    """Yawed box (center (3,), half_extents (3,), yaw) around points (n, 3), world frame.

    The yaw is the principal direction of the points' horizontal spread (PCA in x-y;
    the vertical axis stays world z, like the env's boxes). Half extents are at least
    `min_half_extent` (m), so a flat patch of a surface still gets a thickness.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(pts) == 0:
        raise ValueError("fit_box needs at least one point")
    xy = pts[:, :2] - pts[:, :2].mean(axis=0)
    cov = xy.T @ xy
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[:, int(np.argmax(evals))]
    yaw = float(np.arctan2(major[1], major[0]))
    R = yaw_matrix(yaw)
    local = pts @ R  # coordinates along the box axes
    lo, hi = local.min(axis=0), local.max(axis=0)
    center = R @ (0.5 * (lo + hi))
    half = np.maximum(0.5 * (hi - lo), min_half_extent)
    return center, half, yaw


# ---- circumscribing polytopes -----------------------------------------------------------

FACE_SETS = ("box", "box-corners", "box-edges", "all")


def face_directions(face_set: str = "box-edges") -> np.ndarray:
    """Unit outward normals (F, 3) in the ellipsoid's principal frame.

    "box": the 6 axis directions (the ellipsoid's bounding box). "box-corners": + the
    8 diagonals (14). "box-edges": + the 12 edge directions (+-1, +-1, 0)/sqrt(2) (18),
    which cut the corners in each principal plane. "all": all 26.
    """
    if face_set not in FACE_SETS:
        raise ValueError(f"face_set must be one of {FACE_SETS}, got {face_set!r}")
    dirs = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)], dtype=float)
    nnz = np.count_nonzero(dirs, axis=1)
    keep = {"box": nnz == 1, "box-corners": nnz != 2, "box-edges": nnz <= 2, "all": nnz > 0}
    d = dirs[keep[face_set]]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def polytope_faces(ellipsoid: Ellipsoid, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent half-spaces circumscribing `ellipsoid`: normals (F, 3) world, offsets (F,) m.

    The polytope {x : n_i'(x - c) <= b_i for all i} contains the ellipsoid; face i
    touches it where the outward normal is n_i = R m_i, with b_i = |diag(a) m_i|
    (the support function). Outside the polytope iff max_i n_i'(x - c) - b_i > 0.
    """
    m = np.asarray(directions, dtype=float).reshape(-1, 3)
    normals = m @ ellipsoid.rotation.T
    offsets = np.linalg.norm(m * ellipsoid.semi_axes, axis=1)
    return normals, offsets


def required_gap_width(half_extents, radius: float, inflation: Inflation | str) -> float:
    """Gap (m) along y between two equal unyawed boxes (half extents (3,) m) that their
    inflated bounding ellipsoids leave open, the drone's centre at the boxes' mid-height:
    2 (b_y - h_y), b_y the inflated ellipsoid's y semi-axis. `radius` (m): the agent radius
    plus the planner's clearance; for AXES inflation this is the paper's 2 r + w (sqrt 3 - 1).
    """
    h = np.asarray(half_extents, dtype=float).reshape(3)
    e = box_ellipsoid((0.0, 0.0, 0.0), h, 0.0, radius, inflation)
    return float(2.0 * (e.semi_axes[1] - h[1]))
