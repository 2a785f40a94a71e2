"""A lidar potential-field planner: attraction to the goal, repulsion from nearby lidar hits.

Reads only the observation and `env.unwrapped.planner_interface()` (plain data: the
lidar's ray directions, the agent radius, the action scaling), as every sh-gym
planner must. Velocity command (world frame, m/s):

    v = k_att * goal / |goal| * min(1, |goal| / slowdown)
        + k_rep * sum_i (1/d_i - 1/influence) / d_i^2 * (-u_i)   for d_i < influence

with d_i the clearance of ray i (range minus agent radius) and u_i its world-frame
direction; then clipped to `speed` m/s. No solver, no state beyond the last record.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sh_gym.contract import QUAT, quat_to_matrix


@dataclass(frozen=True)
class PotentialFieldConfig:
    """speed (m/s), k_att (m/s), k_rep (m^3/s), influence (m), slowdown (m)."""

    speed: float = 1.0
    k_att: float = 1.0
    k_rep: float = 0.05
    influence: float = 1.0
    slowdown: float = 1.0

    def __post_init__(self) -> None:
        for name in ("speed", "k_att", "influence", "slowdown"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PotentialFieldConfig.{name} must be > 0")
        if self.k_rep < 0:
            raise ValueError("PotentialFieldConfig.k_rep must be >= 0")


class PotentialField:
    """SB3-style `predict(obs, state, episode_start, deterministic) -> (action, state)`."""

    def __init__(self, env: Any, config: PotentialFieldConfig):
        pi = env.unwrapped.planner_interface()
        self.config = config
        self._dirs = np.asarray(pi.lidar.directions, float)
        self._radius = float(pi.agent_radius)
        self._scaling = pi.action_scaling
        self.last_record: dict[str, Any] = {}

    def reset(self) -> None:
        self.last_record = {}

    def velocity(self, obs: dict) -> np.ndarray:
        c = self.config
        goal = np.asarray(obs["goal"], float)
        dist = float(np.linalg.norm(goal))
        v = np.zeros(3) if dist < 1e-9 else c.k_att * goal / dist * min(1.0, dist / c.slowdown)
        rot = quat_to_matrix(np.asarray(obs["state"], float)[QUAT])
        u = self._dirs @ rot.T  # ray directions in the world frame
        d = np.maximum(np.asarray(obs["lidar"], float) - self._radius, 0.05)
        near = np.isfinite(d) & (d < c.influence)
        if near.any():
            w = (1.0 / d[near] - 1.0 / c.influence) / d[near] ** 2
            v = v - c.k_rep * (w[:, None] * u[near]).sum(axis=0)
        s = float(np.linalg.norm(v))
        return v if s <= c.speed else v * (c.speed / s)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        v = self.velocity(observation)
        self.last_record = {"speed_cmd_mps": float(np.linalg.norm(v))}
        return self._scaling.to_action(v, 0.0), state


def make_potential_field(env: Any, **config: Any) -> PotentialField:
    """`planners.make`-style factory: keyword config = PotentialFieldConfig fields."""
    return PotentialField(env, PotentialFieldConfig(**config))
