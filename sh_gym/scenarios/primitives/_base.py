"""The contract every obstacle primitive meets, and the plain data it hands out.

A primitive is a frozen dataclass with a `center` (m, world) and an optional `motion`
that knows everything about its shape (see `Primitive`). Code outside
`sh_gym.scenarios.primitives` asks the primitive (or the registry) and never tests its
class. The data it returns is plain: numpy arrays, tuples, enums; no PyBullet, no
matplotlib. Units: metres, radians. Frame: world, z up.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

from sh_gym.scenarios.motion import Motion, ScenarioError

Quaternion = tuple[float, float, float, float]  # (x, y, z, w), PyBullet's order
IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)
Plane = Literal["xy", "xz"]
OUTLINE_SEGMENTS = 72  # vertices of a full circle in `outline` polygons


class FieldKind(str, enum.Enum):
    """How the scenario file format reads a primitive's field."""

    NUMBER = "number"  # any finite number
    POSITIVE = "positive"  # a number > 0
    VEC3 = "vec3"  # a list of 3 finite numbers
    POSITIVE_VEC3 = "positive_vec3"  # a list of 3 numbers > 0


@dataclass(frozen=True)
class JsonField:
    """One field of a primitive in the scenario file format: its name, kind, and the
    default used when the file leaves it out (`None`: required)."""

    name: str
    kind: FieldKind
    default: float | None = None


class ShapeKind(str, enum.Enum):
    """The PyBullet geometry a primitive's body is built from (`BodyShape`)."""

    BOX = "box"  # half_extents, local frame rotated by `Primitive.orientation`
    CYLINDER = "cylinder"  # radius, length; axis = local z
    SPHERE = "sphere"  # radius
    CAPSULE = "capsule"  # radius, length (between the cap centres); axis = local z


@dataclass(frozen=True)
class BodyShape:
    """Plain-data description of a primitive's collision and visual shape (m).

    The body's base sits at the primitive's `center` with the primitive's
    `orientation()`; `sh_gym.sim.bodies` turns this into PyBullet shapes.
    """

    kind: ShapeKind
    half_extents: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None


@dataclass(frozen=True)
class EllipsoidAxes:
    """A bounding ellipsoid about the primitive's centre, before any inflation.

    rotation (3, 3): columns are the principal axes (world); semi_axes (3,) in m.
    `exact`: the ellipsoid *is* the obstacle (a sphere), so adding the agent radius
    to every semi-axis is already the exact Minkowski sum.
    """

    rotation: np.ndarray
    semi_axes: np.ndarray
    exact: bool = False


class RayBatch(Protocol):
    """All obstacles of one primitive type, packed for vectorised ray casting.

    `centers` (m, 3) and `radii` (m,) are bounding balls (m, world) used to pick the
    candidate (obstacle, ray) pairs; `intersect` gives the exact entry distance.
    """

    centers: np.ndarray
    radii: np.ndarray

    def refine(self, rel: np.ndarray, dirs: np.ndarray) -> np.ndarray | None:
        """Optional extra (m, n) candidate mask (rel = centres - origin (m, 3), dirs (n, 3))."""

    def intersect(
        self, o: np.ndarray, dT: np.ndarray, ri: np.ndarray, oi: np.ndarray
    ) -> np.ndarray:
        """Entry distance (m) of ray `ri[k]` into obstacle `oi[k]` (inf where it misses).

        `o` (3,) is the rays' origin, `dT` (3, n) their unit directions (world). An
        origin inside the obstacle gives 0.
        """


@runtime_checkable
class Primitive(Protocol):
    """An obstacle primitive: frozen data that knows its whole geometry.

    Class attributes: `TYPE` (the scenario file's `"type"` and the registry key),
    `FIELDS` (the file format's fields, in order; the dataclass takes them as keyword
    arguments, plus `motion`), `COLOR` (RGBA of its PyBullet body).
    """

    TYPE: ClassVar[str]
    FIELDS: ClassVar[tuple[JsonField, ...]]
    COLOR: ClassVar[tuple[float, float, float, float]]
    center: tuple[float, float, float]
    motion: Motion | None

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance (n,) in m from points (n, 3, world): negative inside."""

    def bounding_radius(self) -> float:
        """Radius (m) of the smallest ball about `center` that contains the obstacle."""

    def aabb_half_extents(self) -> np.ndarray:
        """Half sizes (3,) in m of the world axis-aligned bounding box about `center`."""

    def orientation(self) -> Quaternion:
        """The body's orientation (x, y, z, w); identity when the shape needs none."""

    def body_shape(self) -> BodyShape:
        """The collision and visual shape of its PyBullet body."""

    def bounding_ellipsoid(self) -> EllipsoidAxes:
        """An ellipsoid about `center` containing the obstacle (not inflated)."""

    def outline(self, plane: Plane) -> np.ndarray:
        """Polygon (k, 2) in m: the obstacle's projection on the world x-y (top) or
        x-z (side, seen along +y) plane, closed implicitly."""

    @classmethod
    def ray_batch(cls, obstacles: Sequence[Primitive]) -> RayBatch:
        """Pack `obstacles` (all of this class) for `sh_gym.scenarios.raycast`."""


def positive(value, name: str) -> float:
    """`value` as a float > 0; `ScenarioError` naming `name` otherwise."""
    if type(value) is float and 0.0 < value < math.inf:  # the common case, without numpy
        return value
    if not (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and np.isfinite(value)
        and value > 0
    ):
        raise ScenarioError(f"{name} must be a positive number, got {value!r}")
    return value


def finite(value, name: str) -> float:
    """`value` if it is a finite number; `ScenarioError` naming `name` otherwise."""
    if type(value) is float and math.isfinite(value):  # the common case, without numpy
        return value
    if not np.isfinite(value):
        raise ScenarioError(f"{name} must be finite, got {value!r}")
    return value


def hit(t_near: np.ndarray, t_far: np.ndarray, ok: np.ndarray | None = None) -> np.ndarray:
    """Entry distance where the interval [t_near, t_far] is non-empty and ahead, else inf."""
    h = (t_near <= t_far) & (t_far >= 0.0)
    if ok is not None:
        h &= ok
    return np.where(h, np.maximum(t_near, 0.0), np.inf)


def as_points(points) -> np.ndarray:
    """Points as a float (n, 3) array (a single (3,) point becomes (1, 3))."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {pts.shape}")
    return pts


def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation (3, 3) about world z by `yaw` (rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_quat(yaw: float) -> Quaternion:
    """Quaternion (x, y, z, w) of a rotation by `yaw` (rad) about world z."""
    return (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))


def circle(center_2d, radius: float, n: int = OUTLINE_SEGMENTS) -> np.ndarray:
    """Polygon (n, 2) approximating a circle of `radius` (m) about `center_2d`."""
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a)], axis=1) * radius + np.asarray(center_2d)


def stadium(p0, p1, radius: float, n: int = OUTLINE_SEGMENTS) -> np.ndarray:
    """Polygon (k, 2): all points within `radius` (m) of the 2-D segment p0-p1."""
    p0, p1 = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    d = p1 - p0
    length = float(np.hypot(d[0], d[1]))
    if length < 1e-12:
        return circle(0.5 * (p0 + p1), radius, n)
    heading = math.atan2(d[1], d[0])
    half = n // 2
    a1 = heading - 0.5 * math.pi + np.linspace(0.0, math.pi, half + 1)  # cap round p1
    a0 = a1 + math.pi  # cap round p0
    cap1 = p1 + radius * np.stack([np.cos(a1), np.sin(a1)], axis=1)
    cap0 = p0 + radius * np.stack([np.cos(a0), np.sin(a0)], axis=1)
    return np.concatenate([cap1, cap0], axis=0)


def rectangle(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """Polygon (4, 2) of an axis-aligned rectangle."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
