"""A naive baseline that needs no solver: fly straight at the goal ("goal-seeker").

It ignores obstacles entirely, so it collides in clutter; that is the point of a
naive baseline (a floor on every metric, and a planner that exercises the
harness end to end).

Speed profile (world frame, m/s): the command points from the drone to the goal,
with magnitude

    v = cruise_speed * min(1, d / slowdown_radius)

where d is the distance to the goal (m): full cruise speed far away, a linear ramp
to zero inside `slowdown_radius` so it settles on the goal instead of overshooting.
`cruise_speed` defaults to the env's `v_max`. Yaw-rate command is zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.config import knob
from planners.protocol import StepRecord


@dataclass(frozen=True)
class GoalSeekerConfig:
    """cruise_speed: m/s (None = the env's v_max, capped at v_max). slowdown_radius: m."""

    cruise_speed: float | None = knob(None, "m/s", "flight speed (None: the env's v_max)")
    slowdown_radius: float = knob(1.0, "m", "slow down linearly within this of the goal")

    def __post_init__(self) -> None:
        if self.cruise_speed is not None and not (self.cruise_speed > 0):
            raise ValueError(f"cruise_speed must be positive, got {self.cruise_speed!r}")
        if not (self.slowdown_radius > 0):
            raise ValueError(f"slowdown_radius must be positive, got {self.slowdown_radius!r}")


@dataclass(kw_only=True)
class GoalSeekerRecord(StepRecord):
    """The goal seeker's step: the commanded speed (m/s); nothing to solve, no fallback."""

    speed_cmd_mps: float


class GoalSeeker:
    """Flies straight at the goal; SB3-style `predict`, no internal state."""

    def __init__(self, env: Any, config: GoalSeekerConfig | None = None):
        self.config = config or GoalSeekerConfig()
        self._scaling = env.unwrapped.planner_interface().action_scaling
        v_max = float(self._scaling.v_max)
        cs = self.config.cruise_speed
        self.cruise_speed = v_max if cs is None else min(float(cs), v_max)
        self.last_record: GoalSeekerRecord | None = None

    def reset(self) -> None:
        self.last_record = None

    def velocity_command(self, goal_offset: np.ndarray) -> np.ndarray:
        """World-frame velocity (m/s) for the goal offset (goal - position, m)."""
        offset = np.asarray(goal_offset, dtype=float)
        d = float(np.linalg.norm(offset))
        if d < 1e-9:
            return np.zeros(3)
        speed = self.cruise_speed * min(1.0, d / self.config.slowdown_radius)
        return offset / d * speed

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """Action in [-1, 1]^4 for one observation (`obs["goal"]` is used)."""
        v = self.velocity_command(observation["goal"])
        self.last_record = GoalSeekerRecord(speed_cmd_mps=float(np.linalg.norm(v)))
        return self._scaling.to_action(v, 0.0), state


def make_goal_seeker(env: Any, config: GoalSeekerConfig | None = None) -> GoalSeeker:
    """Registry factory: `planners.make("goal-seeker", env, cruise_speed=..., ...)`."""
    return GoalSeeker(env, config)
