"""A tiny env that follows sh_gym's observation and info contract (no simulator).

A point that moves at the commanded velocity (first-order, k = 1, tau = decision
period), spheres as obstacles, a goal; registered as `ShGymTest/Point-v0` when
this module is imported. Used to test the rollout's metrics against known answers.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sh_gym.contract import (
    ActionScaling,
    ClosedLoopModel,
    LidarSpec,
    PlannerInterface,
)
from sh_gym.scenarios.types import Sphere

ENV_ID = "ShGymTest/Point-v0"


class PointEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, goal=(5.0, 0.0, 1.0), spheres=(), v_max=1.0, render_mode=None):
        self.dt = 0.1
        self.goal_pos = np.asarray(goal, float)
        self.spheres = tuple(Sphere(center=tuple(c), radius=r) for c, r in spheres)
        self.scaling = ActionScaling(v_max=v_max, yaw_rate_max=1.0)
        self.render_mode = render_mode
        box = spaces.Box(-np.inf, np.inf, (13,), np.float32)
        self.observation_space = spaces.Dict(
            {
                "state": box,
                "goal": spaces.Box(-np.inf, np.inf, (3,), np.float32),
                "lidar": spaces.Box(0, 8, (2,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1, 1, (4,), np.float32)

    def planner_interface(self) -> PlannerInterface:
        return PlannerInterface(
            lidar=LidarSpec(directions=np.eye(3)[:2], max_range=8.0),
            agent_radius=0.2,
            action_scaling=self.scaling,
            closed_loop=ClosedLoopModel(1.0, self.dt),
            decision_dt=self.dt,
            obstacles=self.spheres,
            goal_tolerance=0.3,
            bounds_min=(-10, -10, 0),
            bounds_max=(10, 10, 5),
        )

    def _clearance(self) -> float:
        if not self.spheres:
            return 8.0
        return min(
            float(np.linalg.norm(self.pos - s.center)) - s.radius - 0.2 for s in self.spheres
        )

    def _obs(self):
        state = np.zeros(13, np.float32)
        state[0:3] = self.pos
        state[9] = 1.0
        return {
            "state": state,
            "goal": (self.goal_pos - self.pos).astype(np.float32),
            "lidar": np.full(2, 8.0, np.float32),
        }

    def _info(self):
        d = float(np.linalg.norm(self.goal_pos - self.pos))
        return {
            "is_success": d < 0.3,
            "collision": self._clearance() < 0,
            "min_clearance": self._clearance(),
            "distance_to_goal": d,
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = np.array([0.0, 0.0, 1.0]) + self.np_random.uniform(-0.05, 0.05, 3)
        return self._obs(), self._info()

    def step(self, action):
        a = np.asarray(action, float)
        self.pos = self.pos + a[:3] * self.scaling.v_max * self.dt
        info = self._info()
        return self._obs(), 0.0, bool(info["is_success"] or info["collision"]), False, info

    def render(self):
        return np.zeros((8, 8, 3), np.uint8)


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=PointEnv, max_episode_steps=300)
