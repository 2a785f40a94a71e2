"""Shared pieces of the scenario data: the error type and obstacle motion.

Units: metres, seconds. Frame: world, z up. Nothing here imports PyBullet.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class ScenarioError(ValueError):
    """A scenario description is malformed. The message names the field (and file)."""


class PathKind(str, enum.Enum):
    """How a moving obstacle moves."""

    LINEAR = "linear"  # constant velocity forever
    BOUNCE = "bounce"  # back and forth along the velocity, `extent` metres from the start each way


def vec3(value, name: str) -> tuple[float, float, float]:
    """`value` as 3 finite floats; `ScenarioError` naming `name` otherwise."""
    if type(value) is tuple and len(value) == 3:  # the generators' case, without numpy
        x, y, z = value
        if (
            type(x) is float
            and type(y) is float
            and type(z) is float
            and math.isfinite(x)
            and math.isfinite(y)
            and math.isfinite(z)
        ):
            return value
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
        object.__setattr__(self, "velocity", vec3(self.velocity, "velocity"))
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
