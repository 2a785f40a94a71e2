"""Cylinder primitive: vertical (axis along world z), finite height, flat caps.

File format: `{"type": "cylinder", "center": [x, y, z], "radius": r, "height": h}` (m;
`center` is the middle of the axis, `height` the full height). The bounding ellipsoid
is the smallest-volume ellipsoid of revolution about the axis that contains the
cylinder: containment needs the rim, rho^2/a^2 + h^2/c^2 <= 1 (h the half height); the
volume ~ a^2 c with s = rho^2/a^2 on the boundary gives a^2 c = rho^2 h / (s sqrt(1 - s)),
smallest at s = 2/3: a = sqrt(3/2) rho (both lateral axes), c = sqrt(3) h.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sh_gym.scenarios.motion import Motion, vec3
from sh_gym.scenarios.primitives._base import (
    IDENTITY,
    BodyShape,
    EllipsoidAxes,
    FieldKind,
    JsonField,
    Plane,
    Quaternion,
    ShapeKind,
    as_points,
    circle,
    hit,
    positive,
    rectangle,
)

SQRT3 = float(np.sqrt(3.0))
CYLINDER_LATERAL = float(np.sqrt(1.5))  # a = sqrt(3/2) rho, see the module docstring
MIN_A = 1e-18  # floor on a ray's squared horizontal length (vertical rays)


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder (axis along world z): centre (m), radius (m), full height (m)."""

    TYPE: ClassVar[str] = "cylinder"
    FIELDS: ClassVar[tuple[JsonField, ...]] = (
        JsonField("center", FieldKind.VEC3),
        JsonField("radius", FieldKind.POSITIVE),
        JsonField("height", FieldKind.POSITIVE),
    )
    COLOR: ClassVar[tuple[float, float, float, float]] = (0.40, 0.30, 0.20, 1.0)

    center: tuple[float, float, float]
    radius: float
    height: float
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "center"))
        positive(self.radius, "radius")
        positive(self.height, "height")

    def signed_distance(self, points) -> np.ndarray:
        rel = as_points(points) - np.asarray(self.center)
        qr = np.hypot(rel[:, 0], rel[:, 1]) - self.radius
        qz = np.abs(rel[:, 2]) - 0.5 * self.height
        outside = np.hypot(np.maximum(qr, 0.0), np.maximum(qz, 0.0))
        inside = np.minimum(np.maximum(qr, qz), 0.0)
        return outside + inside

    def bounding_radius(self) -> float:
        return float(np.hypot(self.radius, 0.5 * self.height))

    def aabb_half_extents(self) -> np.ndarray:
        return np.array([self.radius, self.radius, 0.5 * self.height])

    def orientation(self) -> Quaternion:
        return IDENTITY

    def body_shape(self) -> BodyShape:
        return BodyShape(ShapeKind.CYLINDER, radius=self.radius, length=self.height)

    def bounding_ellipsoid(self) -> EllipsoidAxes:
        a = CYLINDER_LATERAL * float(self.radius)
        c = SQRT3 * 0.5 * float(self.height)
        return EllipsoidAxes(np.eye(3), np.array([a, a, c]))

    def outline(self, plane: Plane) -> np.ndarray:
        x, y, z = self.center
        if plane == "xy":
            return circle((x, y), self.radius)
        r, h = self.radius, 0.5 * self.height
        return rectangle(x - r, x + r, z - h, z + h)

    @classmethod
    def ray_batch(cls, obstacles: Sequence[Cylinder]) -> _CylinderRays:
        return _CylinderRays(obstacles)


class _CylinderRays:
    """Quadratic for the side, slabs for the caps; candidate rays also need a heading
    within the wedge that the axis circle subtends."""

    def __init__(self, cyls: Sequence[Cylinder]) -> None:
        self.centers = np.array([c.center for c in cyls], dtype=float).reshape(-1, 3)
        self.r = np.array([c.radius for c in cyls], dtype=float)
        self.hh = np.array([0.5 * c.height for c in cyls], dtype=float)
        self.radii = np.hypot(self.r, self.hh)  # bounding_radius, vectorised

    def refine(self, rel: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(m, n) mask: the ray's horizontal heading points within asin(r / d_xy) of
        the axis (a necessary condition to meet a vertical cylinder from outside it)."""
        hxy = dirs[:, :2]
        norm = np.sqrt(np.einsum("ij,ij->i", hxy, hxy))
        h = hxy / np.where(norm > 0.0, norm, 1.0)[:, None]  # vertical rays: (0, 0)
        dxy = np.sqrt(np.einsum("ij,ij->i", rel[:, :2], rel[:, :2]))
        r = self.r
        inside = dxy <= r
        safe = np.where(inside, 1.0, dxy)
        cos_half = np.sqrt(np.clip(1.0 - (r / safe) ** 2, 0.0, 1.0)) - 1e-9
        cos_half[inside] = -2.0
        return (rel[:, :2] / safe[:, None]) @ h.T >= cos_half[:, None]

    def intersect(self, o, dT, ri, oi) -> np.ndarray:
        rel = o - self.centers
        cc = (rel[:, 0] ** 2 + rel[:, 1] ** 2 - self.r**2)[oi]
        dx, dy, dz = dT[0][ri], dT[1][ri], dT[2][ri]
        a = np.maximum(dx * dx + dy * dy, MIN_A)
        b = rel[oi, 0] * dx + rel[oi, 1] * dy
        disc = b * b - a * cc
        sq = np.sqrt(disc)  # nan where disc < 0: no hit (masked by `ok`)
        inv_a = 1.0 / a
        inv_z = 1.0 / dz
        z1 = (-self.hh - rel[:, 2])[oi] * inv_z
        z2 = (self.hh - rel[:, 2])[oi] * inv_z
        t_near = np.maximum((-b - sq) * inv_a, np.minimum(z1, z2))
        t_far = np.minimum((sq - b) * inv_a, np.maximum(z1, z2))
        return hit(t_near, t_far, disc >= 0.0)
