"""Sphere primitive.

File format: `{"type": "sphere", "center": [x, y, z], "radius": r}` (m). Its bounding
ellipsoid is the sphere itself, so inflating it by the agent radius is exact.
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
)


@dataclass(frozen=True)
class Sphere:
    """Sphere: centre (m, world), radius (m)."""

    TYPE: ClassVar[str] = "sphere"
    FIELDS: ClassVar[tuple[JsonField, ...]] = (
        JsonField("center", FieldKind.VEC3),
        JsonField("radius", FieldKind.POSITIVE),
    )
    COLOR: ClassVar[tuple[float, float, float, float]] = (0.35, 0.45, 0.70, 1.0)

    center: tuple[float, float, float]
    radius: float
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "center"))
        positive(self.radius, "radius")

    def signed_distance(self, points) -> np.ndarray:
        return np.linalg.norm(as_points(points) - np.asarray(self.center), axis=1) - self.radius

    def bounding_radius(self) -> float:
        return float(self.radius)

    def aabb_half_extents(self) -> np.ndarray:
        return np.full(3, self.radius)

    def orientation(self) -> Quaternion:
        return IDENTITY

    def body_shape(self) -> BodyShape:
        return BodyShape(ShapeKind.SPHERE, radius=self.radius)

    def bounding_ellipsoid(self) -> EllipsoidAxes:
        return EllipsoidAxes(np.eye(3), np.full(3, float(self.radius)), exact=True)

    def outline(self, plane: Plane) -> np.ndarray:
        x, y, z = self.center
        return circle((x, y) if plane == "xy" else (x, z), self.radius)

    @classmethod
    def ray_batch(cls, obstacles: Sequence[Sphere]) -> _SphereRays:
        return _SphereRays(obstacles)


class _SphereRays:
    """The ray-sphere quadratic."""

    def __init__(self, spheres: Sequence[Sphere]) -> None:
        self.centers = np.array([s.center for s in spheres], dtype=float).reshape(-1, 3)
        self.r = np.array([s.radius for s in spheres], dtype=float)
        self.radii = self.r

    def refine(self, rel, dirs):
        return None

    def intersect(self, o, dT, ri, oi) -> np.ndarray:
        rel = o - self.centers
        cc = (np.einsum("ij,ij->i", rel, rel) - self.r**2)[oi]
        b = rel[oi, 0] * dT[0][ri] + rel[oi, 1] * dT[1][ri] + rel[oi, 2] * dT[2][ri]
        disc = b * b - cc
        sq = np.sqrt(disc)
        return hit(-b - sq, sq - b, disc >= 0.0)
