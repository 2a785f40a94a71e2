"""Plain-data description of a scenario: obstacles, start, goal, bounds.

Units: metres, radians, seconds. Frame: world, z up, floor at z = 0.
Everything here is frozen, picklable data: planners read it, the simulator
builds bodies from it, and nothing here imports PyBullet. The obstacle primitives
live one per module in `sh_gym.scenarios.primitives`; they are re-exported here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sh_gym.scenarios.motion import Motion, PathKind, ScenarioError, vec3
from sh_gym.scenarios.primitives import (
    PRIMITIVES,
    Box,
    Capsule,
    Cylinder,
    Primitive,
    Sphere,
)

# Any registered primitive (`sh_gym.scenarios.primitives.PRIMITIVES`).
Obstacle = Primitive

__all__ = [
    "PRIMITIVES",
    "Box",
    "Capsule",
    "Cylinder",
    "Motion",
    "Obstacle",
    "PathKind",
    "ScenarioError",
    "ScenarioSpec",
    "Sphere",
    "at_time",
    "vec3",
]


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
