"""Box primitive: a box rotated by `yaw` about world z.

File format: `{"type": "box", "center": [x, y, z], "half_extents": [hx, hy, hz],
"yaw": 0.0}` (m, rad; `yaw` optional). The bounding ellipsoid has semi-axes sqrt(3) h
along the box axes: the ellipsoid through the 8 corners with the box's own axis ratios
(sqrt(3)/2 times the full side lengths, as in Lin, Zhu and Alonso-Mora, ICRA 2020), so
a planner that inflates it by the agent radius r needs a gap of `ellipsoid_gap_width`
= 2 r + w (sqrt(3) - 1) between two boxes of width w.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sh_gym.scenarios.motion import Motion, ScenarioError, vec3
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
    finite,
    hit,
    yaw_matrix,
    yaw_quat,
)

SQRT3 = float(np.sqrt(3.0))


def ellipsoid_gap_width(box_width, agent_radius: float):
    """Gap (m) a bounding-ellipsoid planner needs between two boxes of width `box_width` (m).

    Each box's ellipsoid (semi-axes sqrt(3) h, then + r) reaches (sqrt(3) - 1) w / 2 + r
    past the face centre, so the free width 2 r + w (sqrt(3) - 1) is the least that
    stays open. Works on floats and numpy arrays.
    """
    return 2.0 * agent_radius + box_width * (math.sqrt(3.0) - 1.0)


@dataclass(frozen=True)
class Box:
    """Axis-aligned-in-yaw box: centre (m, world), half extents (m), yaw about z (rad)."""

    TYPE: ClassVar[str] = "box"
    FIELDS: ClassVar[tuple[JsonField, ...]] = (
        JsonField("center", FieldKind.VEC3),
        JsonField("half_extents", FieldKind.POSITIVE_VEC3),
        JsonField("yaw", FieldKind.NUMBER, 0.0),
    )
    COLOR: ClassVar[tuple[float, float, float, float]] = (0.55, 0.57, 0.62, 1.0)

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec3(self.center, "center"))
        object.__setattr__(self, "half_extents", vec3(self.half_extents, "half_extents"))
        if min(self.half_extents) <= 0:
            raise ScenarioError(f"half_extents must be positive, got {self.half_extents}")
        finite(self.yaw, "yaw")

    def to_local(self, points) -> np.ndarray:
        """Points (n, 3) in the box's frame: origin at its centre, axes rotated by its yaw."""
        rel = as_points(points) - np.asarray(self.center)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        out = np.empty_like(rel)
        out[:, 0] = c * rel[:, 0] + s * rel[:, 1]
        out[:, 1] = -s * rel[:, 0] + c * rel[:, 1]
        out[:, 2] = rel[:, 2]
        return out

    def signed_distance(self, points) -> np.ndarray:
        q = np.abs(self.to_local(points)) - np.asarray(self.half_extents)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside

    def bounding_radius(self) -> float:
        return float(np.linalg.norm(self.half_extents))

    def aabb_half_extents(self) -> np.ndarray:
        hx, hy, hz = self.half_extents
        cy, sy = abs(np.cos(self.yaw)), abs(np.sin(self.yaw))
        return np.array([cy * hx + sy * hy, sy * hx + cy * hy, hz])

    def orientation(self) -> Quaternion:
        return yaw_quat(self.yaw) if self.yaw != 0.0 else IDENTITY

    def body_shape(self) -> BodyShape:
        return BodyShape(ShapeKind.BOX, half_extents=self.half_extents)

    def bounding_ellipsoid(self) -> EllipsoidAxes:
        h = np.asarray(self.half_extents, dtype=float).reshape(3)
        return EllipsoidAxes(yaw_matrix(self.yaw), SQRT3 * h)

    def corners_xy(self) -> np.ndarray:
        """The 4 corners (4, 2) of the footprint, world x-y (m), counter-clockwise."""
        hx, hy, _ = self.half_extents
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.center[:2])

    def outline(self, plane: Plane) -> np.ndarray:
        corners = self.corners_xy()
        if plane == "xy":
            return corners
        xs = corners[:, 0]
        z0, z1 = self.center[2] - self.half_extents[2], self.center[2] + self.half_extents[2]
        return np.array([[xs.min(), z0], [xs.max(), z0], [xs.max(), z1], [xs.min(), z1]])

    @classmethod
    def ray_batch(cls, obstacles: Sequence[Box]) -> _BoxRays:
        return _BoxRays(obstacles)


class _BoxRays:
    """Slab test in each box's frame (the direction rotated by -yaw per pair)."""

    def __init__(self, boxes: Sequence[Box]) -> None:
        self.centers = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
        self.half = np.array([b.half_extents for b in boxes], dtype=float).reshape(-1, 3)
        yaw = np.array([b.yaw for b in boxes], dtype=float)
        self.cos, self.sin = np.cos(yaw), np.sin(yaw)
        # bounding_radius per box, on Python floats (cheaper than numpy for a few boxes)
        self.radii = np.array([math.hypot(*b.half_extents) for b in boxes], dtype=float)

    def refine(self, rel, dirs):
        return None

    def intersect(self, o, dT, ri, oi) -> np.ndarray:
        rel = o - self.centers
        c, s = self.cos, self.sin
        local = (c * rel[:, 0] + s * rel[:, 1], c * rel[:, 1] - s * rel[:, 0], rel[:, 2])
        dx, dy = dT[0][ri], dT[1][ri]
        cp, sp = c[oi], s[oi]
        dl = (cp * dx + sp * dy, cp * dy - sp * dx, dT[2][ri])
        t_near = t_far = None
        for k in range(3):
            h = self.half[:, k]
            inv = 1.0 / dl[k]
            t1 = (-h - local[k])[oi] * inv
            t2 = (h - local[k])[oi] * inv
            lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
            t_near = lo if t_near is None else np.maximum(t_near, lo)
            t_far = hi if t_far is None else np.minimum(t_far, hi)
        return hit(t_near, t_far)
