"""A tiny env with the sh_gym observation contract, for RL tests that must not need PyBullet.

A point mass flies at the commanded world velocity (first-order lag) toward a goal
4 m ahead, past one vertical cylinder; a Fibonacci-sphere lidar of 64 rays sees the
cylinder and the floor. Obs, info and `planner_interface()` follow sh_gym/contract.py.
Registered as "RLTest/PointMass-v0" on import (use "tests.rl.point_env:RLTest/PointMass-v0").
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

N_RAYS, MAX_RANGE, RADIUS, DT = 64, 8.0, 0.15, 0.1


def fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = i * np.pi * (3 - np.sqrt(5))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


class PointMassEnv(gym.Env):
    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self) -> None:
        self.dirs = fibonacci_sphere(N_RAYS)
        self.observation_space = spaces.Dict(
            {
                "state": spaces.Box(-np.inf, np.inf, (13,), np.float32),
                "goal": spaces.Box(-np.inf, np.inf, (3,), np.float32),
                "lidar": spaces.Box(0.0, MAX_RANGE, (N_RAYS,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.scaling = ActionScaling(v_max=2.0, yaw_rate_max=1.0)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = np.array([0.0, 0.0, 1.0])
        self.vel = np.zeros(3)
        self.goal = np.array([4.0, self.np_random.uniform(-1, 1), 1.0])
        self.cyl = np.array([2.0, self.np_random.uniform(-1.5, 1.5)])
        self.t = 0
        return self._obs(), self._info()

    def _clearance(self) -> float:
        return float(np.linalg.norm(self.pos[:2] - self.cyl) - 0.3 - RADIUS)

    def _obs(self):
        d = self.dirs
        o = self.pos[:2] - self.cyl  # ray-cylinder (radius 0.3) in the xy plane
        a = d[:, 0] ** 2 + d[:, 1] ** 2 + 1e-12
        b = 2 * (o[0] * d[:, 0] + o[1] * d[:, 1])
        c = o @ o - 0.09
        disc = b * b - 4 * a * c
        t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
        t = np.where(t > 0, t, np.inf)
        floor = np.where(d[:, 2] < 0, -self.pos[2] / np.minimum(d[:, 2], -1e-12), np.inf)
        ranges = np.minimum(np.minimum(t, floor), MAX_RANGE)
        state = np.zeros(13)
        state[0:3], state[3:6], state[9] = self.pos, self.vel, 1.0
        return {
            "state": state.astype(np.float32),
            "goal": (self.goal - self.pos).astype(np.float32),
            "lidar": ranges.astype(np.float32),
        }

    def _info(self):
        dist = float(np.linalg.norm(self.goal - self.pos))
        clear = self._clearance()
        return {
            "is_success": dist < 0.3,
            "collision": clear < 0,
            "min_clearance": clear,
            "distance_to_goal": dist,
        }

    def step(self, action):
        a = np.asarray(action, dtype=float)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"bad action {action!r}")
        u = np.clip(a[:3], -1, 1) * self.scaling.v_max
        self.vel += (u - self.vel) * (DT / 0.2)
        self.pos = self.pos + self.vel * DT
        self.t += 1
        info = self._info()
        out = bool(abs(self.pos[1]) > 3 or not 0.2 < self.pos[2] < 3)
        terminated = bool(info["is_success"] or info["collision"] or out)
        reward = -float(np.linalg.norm(self.goal - self.pos)) * 0.01
        return self._obs(), reward, terminated, bool(self.t >= 80 and not terminated), info

    def planner_interface(self) -> PlannerInterface:
        return PlannerInterface(
            lidar=LidarSpec(directions=self.dirs, max_range=MAX_RANGE),
            agent_radius=RADIUS,
            action_scaling=self.scaling,
            closed_loop=ClosedLoopModel(k=1.0, tau=0.2),
            decision_dt=DT,
            obstacles=(),
            goal_tolerance=0.3,
            bounds_min=(-1.0, -3.0, 0.2),
            bounds_max=(6.0, 3.0, 3.0),
        )


ENV_ID = "RLTest/PointMass-v0"
SCENARIO = f"tests.rl.point_env:{ENV_ID}"
if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=PointMassEnv)
