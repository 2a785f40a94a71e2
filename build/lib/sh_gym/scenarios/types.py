"""Plain-data description of a scenario: obstacles, start, goal, bounds.

Units: metres, radians, seconds. Frame: world, z up, floor at z = 0.
Everything here is frozen, picklable data: planners read it, the simulator
builds bodies from it, and nothing here imports PyBullet.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np


class ScenarioError(ValueError):
    """A scenario description is malformed. The message names the field (and file)."""


class PathKind(str, enum.Enum):
    """How a moving obstacle moves."""

    LINEAR = "linear"  # constant velocity forever
    BOUNCE = "bounce"  # back and forth along the velocity, `extent` metres from the start each way


def _vec3(value, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{name} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class Motion:
    """Motion of an obstacle's centre: `velocity` (m/s, world) and the path kind.

    For `BOUNCE` the centre oscillates between `start - extent * v/|v|` and
    `start + extent * v/|v|` (triangle wave, speed |v|). `extent` in metres.
    """

    velocity: tuple[float, float, float]
    kind: PathKind = PathKind.LINEAR
    extent: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _vec3(self.velocity, "velocity"))
        object.__setattr__(self, "kind", PathKind(self.kind))
        if not (np.isfinite(self.extent) and self.extent > 0):
            raise ScenarioError(f"extent must be a positive number, got {self.extent!r}")

    def offset(self, t: float) -> np.ndarray:
        """Displacement (m) of the centre from its initial position at time `t` (s)."""
        return np.array(self._offset(t))

    def _offset(self, t: float) -> tuple[float, float, float]:
        # plain floats: called for every moving obstacle at every physics step
        vx, vy, vz = self.velocity
        t = float(t)
        if self.kind is PathKind.LINEAR:
            return (vx * t, vy * t, vz * t)
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed == 0.0:
            return (0.0, 0.0, 0.0)
        # triangle wave in [-extent, extent], starting at 0 moving along +v
        e = self.extent
        phase = (t % (4.0 * e / speed)) * speed  # distance travelled within one period
        s = phase if phase < e else (2 * e - phase if phase < 3 * e else phase - 4 * e)
        k = s / speed
        return (vx * k, vy * k, vz * k)


@dataclass(frozen=True)
class Box:
    """Axis-aligned-in-yaw box: centre (m, world), half extents (m), yaw about z (rad)."""

    center: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "half_extents", _vec3(self.half_extents, "half_extents"))
        if min(self.half_extents) <= 0:
            raise ScenarioError(f"half_extents must be positive, got {self.half_extents}")
        if not np.isfinite(self.yaw):
            raise ScenarioError(f"yaw must be finite, got {self.yaw!r}")


@dataclass(frozen=True)
class Cylinder:
    """Vertical cylinder (axis along world z): centre (m), radius (m), full height (m)."""

    center: tuple[float, float, float]
    radius: float
    height: float
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        for name in ("radius", "height"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ScenarioError(f"{name} must be a positive number, got {v!r}")


@dataclass(frozen=True)
class Sphere:
    """Sphere: centre (m, world), radius (m)."""

    center: tuple[float, float, float]
    radius: float
    motion: Motion | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        if not (
            isinstance(self.radius, (int, float)) and np.isfinite(self.radius) and self.radius > 0
        ):
            raise ScenarioError(f"radius must be a positive number, got {self.radius!r}")


Obstacle = Box | Cylinder | Sphere


def at_time(obstacle: Obstacle, t: float) -> Obstacle:
    """The obstacle with its centre moved to where its motion puts it at time `t` (s)."""
    if obstacle.motion is None:
        return obstacle
    if not math.isfinite(t):
        raise ValueError(f"t must be finite, got {t!r}")
    dx, dy, dz = obstacle.motion._offset(t)
    cx, cy, cz = obstacle.center
    # a validated obstacle moved by a finite offset: copy it without re-validating (fast)
    moved = object.__new__(type(obstacle))
    moved.__dict__.update(obstacle.__dict__)
    object.__setattr__(moved, "center", (cx + dx, cy + dy, cz + dz))
    return moved


@dataclass(frozen=True)
class ScenarioSpec:
    """A complete scenario. World frame, z up; a floor at z = 0 is always present.

    bounds_min/bounds_max: axis-aligned flight volume (m); leaving it ends the episode.
    start_position (m), start_yaw (rad); goal_position (m), goal_tolerance (m);
    time_limit (s) sets the episode's step limit at the env's decision rate.
    """

    name: str
    start_position: tuple[float, float, float]
    goal_position: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...] = ()
    start_yaw: float = 0.0
    goal_tolerance: float = 0.3
    bounds_min: tuple[float, float, float] = (-5.0, -5.0, 0.0)
    bounds_max: tuple[float, float, float] = (15.0, 5.0, 6.0)
    time_limit: float = 40.0
    metadata: dict = field(default_factory=dict, compare=False)
