"""A room scenario: a walled box with free-standing pillars between start and goal.

The generator is a `sh_gym.scenarios.ScenarioGenerator`: a frozen parameter dataclass
(validated, raising `ScenarioError` naming the field) and a pure `build(rng, params)`.
World frame, z up, metres; start near the west wall, goal near the east wall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sh_gym.scenarios import Cylinder, ScenarioError, ScenarioGenerator, ScenarioSpec
from sh_gym.scenarios.geometry import min_signed_distance


@dataclass(frozen=True)
class RoomParams:
    """length (x) and width (y) of the room (m); n_pillars of radius pillar_radius (m),
    placed uniformly at random (per seed) in the middle 60 % of the room, keeping 1 m
    from start and goal; jitter (m): uniform start/goal offset per seed."""

    length: float = 10.0
    width: float = 6.0
    height: float = 3.0
    n_pillars: int = 4
    pillar_radius: float = 0.3
    jitter: float = 0.2
    time_limit: float = 30.0

    def __post_init__(self) -> None:
        for name in ("length", "width", "height", "pillar_radius", "time_limit"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0):
                raise ScenarioError(f"RoomParams.{name} must be a number > 0, got {v!r}")
        if self.length < 4.0 or self.width < 2.5:
            raise ScenarioError(
                f"RoomParams.length must be >= 4 and width >= 2.5 m, got {self.length}, "
                f"{self.width}"
            )
        if not (isinstance(self.n_pillars, int) and self.n_pillars >= 0):
            raise ScenarioError(f"RoomParams.n_pillars must be an int >= 0, got {self.n_pillars!r}")
        if not (0 <= self.jitter < 0.5):
            raise ScenarioError(f"RoomParams.jitter must be in [0, 0.5), got {self.jitter!r}")


def build_room(rng: np.random.Generator, p: RoomParams) -> ScenarioSpec:
    """The room for one seed (all randomness from `rng`)."""
    z = min(1.5, p.height / 2)
    start = np.array([1.0, 0.0, z]) + np.r_[rng.uniform(-p.jitter, p.jitter, 2), 0.0]
    goal = np.array([p.length - 1.0, 0.0, z]) + np.r_[rng.uniform(-p.jitter, p.jitter, 2), 0.0]
    pillars: list[Cylinder] = []
    for _ in range(50 * max(1, p.n_pillars)):
        if len(pillars) == p.n_pillars:
            break
        c = (
            rng.uniform(0.2 * p.length, 0.8 * p.length),
            rng.uniform(-p.width / 2 + 0.5, p.width / 2 - 0.5),
            p.height / 2,
        )
        cyl = Cylinder(center=c, radius=p.pillar_radius, height=p.height)
        if min_signed_distance([cyl], np.vstack([start, goal])).min() < 1.0:
            continue
        pillars.append(cyl)
    return ScenarioSpec(
        name="Room",
        start_position=tuple(start),
        goal_position=tuple(goal),
        obstacles=tuple(pillars),
        bounds_min=(0.0, -p.width / 2, 0.0),
        bounds_max=(p.length, p.width / 2, p.height),
        time_limit=p.time_limit,
    )


ROOM = ScenarioGenerator("Room", RoomParams, build_room, (RoomParams.__doc__ or "").strip())
