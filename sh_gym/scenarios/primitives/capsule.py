"""Capsule primitive: every point within `radius` of a segment (a cylinder with
hemispherical caps), the segment in any direction.

Parametrisation (m, rad; world frame, z up): the segment runs from
`center - half_length * u` to `center + half_length * u`, with the unit axis

    u = (sin(tilt) cos(yaw), sin(tilt) sin(yaw), cos(tilt)),

so `tilt` is the angle from world z (0: upright, pi/2: horizontal) and `yaw` the
heading of the tilt about world z (as a box's yaw). The capsule's whole length along
u is 2 (half_length + radius). As a rotation, the axis is the local z axis turned by
R = Rz(yaw) Ry(tilt), which is PyBullet's GEOM_CAPSULE (axis local z, `height` =
2 half_length between the cap centres).

File format: `{"type": "capsule", "center": [x, y, z], "radius": r, "half_length": l,
"yaw": 0.0, "tilt": 0.0}` (`yaw` and `tilt` optional).

Bounding ellipsoid: the smallest-volume spheroid about the axis (semi-axes a, a across,
c along u) that contains the capsule. It contains it iff it contains the caps: with
x = cos(angle from u) on a cap, g(x) = r^2 (1 - x^2) / (1 - (l + r x)^2 / c^2) <= a^2 for
x in [0, 1]. dg/dx = 0 reduces to r l x^2 + (l^2 + r^2 - c^2) x + r l = 0, whose roots
multiply to 1, so the smaller one is the only interior candidate: a^2(c) is the larger
of g(0) and g(x_small) (closed form). The volume ~ a^2(c) c is then minimised over
c in (l + r, 3 (l + r)] (grid, then golden section; a sphere, l -> 0, gives a = c = r).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sh_gym.scenarios.motion import Motion, vec3
from sh_gym.scenarios.primitives._base import (
    BodyShape,
    EllipsoidAxes,
    FieldKind,
    JsonField,
    Plane,
    Quaternion,
    ShapeKind,
    as_points,
    finite,
    hit,
    positive,
    stadium,
)
from sh_gym.scenarios.primitives.cylinder import MIN_A


def _lateral_sq(c: float, half_length: float, radius: float) -> float:
    """a^2: the least lateral semi-axis squared of a spheroid with axial semi-axis c that
    contains the capsule (see the module docstring)."""
    ell, r = half_length, radius

    def g(x: float) -> float:
        den = 1.0 - (ell + r * x) ** 2 / (c * c)
        return r * r * (1.0 - x * x) / den if den > 0.0 else math.inf

    if c <= ell + r:
        return math.inf  # the tip pokes out whatever a is
    best = g(0.0)
    p = c * c - ell * ell - r * r
    # disc > 0 for every c > l + r; clamp the rounding near c = l + r
    disc = max(p * p - 4.0 * r * r * ell * ell, 0.0)
    x = (p - math.sqrt(disc)) / (2.0 * r * ell)
    if 0.0 < x < 1.0:
        best = max(best, g(x))
    return best


@functools.lru_cache(maxsize=1024)
def min_volume_spheroid(half_length: float, radius: float) -> tuple[float, float]:
    """(a, c) in m: lateral and axial semi-axes of the smallest-volume spheroid about a
    capsule's axis that contains it (half_length l, radius r; see the module docstring)."""
    lo = (half_length + radius) * (1.0 + 1e-6)
    hi = 3.0 * lo

    def volume(c: float) -> float:
        return _lateral_sq(c, half_length, radius) * c

    grid = np.linspace(lo, hi, 129)
    k = int(np.argmin([volume(float(c)) for c in grid]))
    a_, b_ = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, 128)])
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(60):  # golden section on the bracket round the best grid point
        c1, c2 = b_ - inv_phi * (b_ - a_), a_ + inv_phi * (b_ - a_)
        if volume(c1) <= volume(c2):
            b_ = c2
        else:
            a_ = c1
    c = 0.5 * (a_ + b_)
    # containment holds for any c; a little slack covers the rounding in a^2(c)
    return math.sqrt(_lateral_sq(c, half_length, radius)) * (1.0 + 1e-12), c


@dataclass(frozen=True)
class Capsule:
    """Capsule: centre (m, world), radius (m), half_length of the axis segment (m), axis
    direction by `yaw` (rad, about world z) and `tilt` (rad, from world z); see module."""

    TYPE: ClassVar[str] = "capsule"
    FIELDS: ClassVar[tuple[JsonField, ...]] = (
        JsonField("center", FieldKind.VEC3),
        JsonField("radius", FieldKind.POSITIVE),
        JsonField("half_length", FieldKind.POSITIVE),
        JsonField("yaw", FieldKind.NUMBER, 0.0),
        JsonField("tilt", FieldKind.NUMBER, 0.0),
    )
    COLOR: ClassVar[tuple[float, float, float, float]] = (0.30, 0.55, 0.40, 1.0)

    center: tuple[float, float, float]
    radius: float
    half_length: float
    yaw: float = 0.0
    tilt: float = 0.0
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "center"))
        positive(self.radius, "radius")
        positive(self.half_length, "half_length")
        finite(self.yaw, "yaw")
        finite(self.tilt, "tilt")

    @property
    def axis(self) -> np.ndarray:
        """Unit axis direction u (3,), world frame."""
        st = math.sin(self.tilt)
        return np.array([st * math.cos(self.yaw), st * math.sin(self.yaw), math.cos(self.tilt)])

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """The segment's ends (3,) each, m, world: centre -/+ half_length * u."""
        c, hu = np.asarray(self.center), self.half_length * self.axis
        return c - hu, c + hu

    def rotation(self) -> np.ndarray:
        """R = Rz(yaw) Ry(tilt) (3, 3); its third column is the axis u."""
        cy, sy = math.cos(self.yaw), math.sin(self.yaw)
        ct, st = math.cos(self.tilt), math.sin(self.tilt)
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[ct, 0.0, st], [0.0, 1.0, 0.0], [-st, 0.0, ct]])
        return rz @ ry

    def signed_distance(self, points) -> np.ndarray:
        rel = as_points(points) - np.asarray(self.center)
        u = self.axis
        s = np.clip(rel @ u, -self.half_length, self.half_length)
        return np.linalg.norm(rel - s[:, None] * u, axis=1) - self.radius

    def bounding_radius(self) -> float:
        return float(self.half_length + self.radius)

    def aabb_half_extents(self) -> np.ndarray:
        return np.abs(self.axis) * self.half_length + self.radius

    def orientation(self) -> Quaternion:
        # q = q_z(yaw) * q_y(tilt), (x, y, z, w)
        cz, sz = math.cos(0.5 * self.yaw), math.sin(0.5 * self.yaw)
        cy, sy = math.cos(0.5 * self.tilt), math.sin(0.5 * self.tilt)
        return (-sz * sy, cz * sy, sz * cy, cz * cy)

    def body_shape(self) -> BodyShape:
        return BodyShape(ShapeKind.CAPSULE, radius=self.radius, length=2.0 * self.half_length)

    def bounding_ellipsoid(self) -> EllipsoidAxes:
        a, c = min_volume_spheroid(float(self.half_length), float(self.radius))
        return EllipsoidAxes(self.rotation(), np.array([a, a, c]))

    def outline(self, plane: Plane) -> np.ndarray:
        # the projection of a capsule is the 2-D capsule round the projected segment
        p0, p1 = self.endpoints()
        k = [0, 1] if plane == "xy" else [0, 2]
        return stadium(p0[k], p1[k], self.radius)

    @classmethod
    def ray_batch(cls, obstacles: Sequence[Capsule]) -> _CapsuleRays:
        return _CapsuleRays(obstacles)


class _CapsuleRays:
    """The capsule is the union of a finite cylinder (quadratic across the axis, slab
    along it) and two end spheres, all convex: its entry distance is the least of theirs."""

    def __init__(self, caps: Sequence[Capsule]) -> None:
        self.centers = np.array([c.center for c in caps], dtype=float).reshape(-1, 3)
        self.u = np.array([c.axis for c in caps], dtype=float).reshape(-1, 3)
        self.r = np.array([c.radius for c in caps], dtype=float)
        self.hl = np.array([c.half_length for c in caps], dtype=float)
        self.radii = self.hl + self.r

    def refine(self, rel, dirs):
        return None

    def intersect(self, o, dT, ri, oi) -> np.ndarray:
        rel = o - self.centers  # (m, 3)
        u = self.u
        s0 = np.einsum("ij,ij->i", rel, u)
        w0 = rel - s0[:, None] * u
        cc = np.einsum("ij,ij->i", w0, w0) - self.r**2
        d = (dT[0][ri], dT[1][ri], dT[2][ri])
        uo = u[oi]
        sd = d[0] * uo[:, 0] + d[1] * uo[:, 1] + d[2] * uo[:, 2]
        wd = [d[k] - sd * uo[:, k] for k in range(3)]
        w0o = w0[oi]
        a = np.maximum(wd[0] * wd[0] + wd[1] * wd[1] + wd[2] * wd[2], MIN_A)
        b = w0o[:, 0] * wd[0] + w0o[:, 1] * wd[1] + w0o[:, 2] * wd[2]
        disc = b * b - a * cc[oi]
        sq = np.sqrt(disc)
        inv_a, inv_s = 1.0 / a, 1.0 / sd
        hl, s0o = self.hl[oi], s0[oi]
        z1, z2 = (-hl - s0o) * inv_s, (hl - s0o) * inv_s
        t_near = np.maximum((-b - sq) * inv_a, np.minimum(z1, z2))
        t_far = np.minimum((sq - b) * inv_a, np.maximum(z1, z2))
        t = hit(t_near, t_far, disc >= 0.0)
        r2 = (self.r**2)[oi]
        for sign in (-1.0, 1.0):  # the end spheres at centre + sign * half_length * u
            e = rel - sign * self.hl[:, None] * u
            ee = np.einsum("ij,ij->i", e, e)[oi]
            eo = e[oi]
            be = eo[:, 0] * d[0] + eo[:, 1] * d[1] + eo[:, 2] * d[2]
            de = be * be - (ee - r2)
            sqe = np.sqrt(de)
            np.minimum(t, hit(-be - sqe, sqe - be, de >= 0.0), out=t)
        return t
