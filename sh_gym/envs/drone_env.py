"""The Gymnasium drone navigation env: a lidar-equipped quadrotor flies to a goal."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from sh_gym.contract import (
    ActionScaling,
    ClosedLoopModel,
    PlannerInterface,
)
from sh_gym.envs.camera import camera_fov, camera_pose
from sh_gym.envs.config import ActionType, CameraView, RewardConfig
from sh_gym.envs.spaces import POS_LIMIT, action_space, observation_space, state_high
from sh_gym.scenarios.types import ScenarioSpec, at_time
from sh_gym.sim.controller import ControllerGains, RateController, VelocityController
from sh_gym.sim.quadrotor import GRAVITY, MotorModel, QuadrotorParams


class ResetNeededError(gym.error.ResetNeeded, RuntimeError):
    """`step` before `reset` (a `gymnasium.error.ResetNeeded` and a `RuntimeError`)."""


class EnvClosedError(gym.error.ClosedEnvironmentError, RuntimeError):
    """Any call after `close` (a `gymnasium.error.ClosedEnvironmentError`, `RuntimeError`)."""


def check_rates(physics_hz, decision_hz, v_max, yaw_rate_max) -> int:
    """Validate the env's rates (Hz) and command scales; returns the substeps per decision."""
    if not (physics_hz > 0 and decision_hz > 0):
        raise ValueError("physics_hz and decision_hz must be positive")
    ratio = physics_hz / decision_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(
            f"physics_hz ({physics_hz}) must be an integer multiple of decision_hz ({decision_hz})"
        )
    if not (v_max > 0 and yaw_rate_max > 0):
        raise ValueError("v_max and yaw_rate_max must be positive")
    return int(round(ratio))


def resolve_fixed_scenario(scenario, scenario_params: Mapping) -> ScenarioSpec | None:
    """The scenario if it is fixed (file, dict, spec); None for a built-in generator,
    whose parameters are checked here with a throwaway generator."""
    from sh_gym import scenarios

    s = scenario
    if isinstance(s, ScenarioSpec):
        spec = s
    elif isinstance(s, str) and s in scenarios.scenario_names():
        scenarios.make_scenario(s, np.random.default_rng(0), **scenario_params)
        return None
    else:
        spec = scenarios.load_scenario(s)
    if scenario_params:
        raise TypeError(
            f"scenario parameters {sorted(scenario_params)} only apply to a built-in scenario name"
        )
    return spec


class DroneNavEnv(gym.Env):
    """Quadrotor navigation to a goal through obstacles, sensed with a 3D lidar.

    ## Description
    A 250-mm-class quadrotor (`sh_gym.sim.quadrotor.QuadrotorParams`: 0.752 kg,
    Agilicious/NeuroBEM airframe) is simulated in PyBullet at `physics_hz` (240 Hz):
    four rotor thrusts with first-order motor dynamics, the yaw reaction torque,
    linear drag and gravity. A cascaded controller (velocity -> attitude -> body
    rate) runs every physics step. The agent decides at `decision_hz` (10 Hz, the
    lidar rate). The scenario (obstacles, start, goal, bounds, time limit) is a
    built-in generator drawn from `reset(seed=...)`, a JSON file or a dict.

    ## Action Space
    `Box(-1, 1, (4,), float32)`, scaled inside the env (see `ActionType`):
    - `velocity` (default): a[0:3] x `v_max` (2 m/s) = velocity command, world
      frame; a[3] x `yaw_rate_max` (1 rad/s) = yaw-rate command. The closed loop
      behaves like v_dot = (k u - v) / tau, with `k`, `tau` in `planner_interface()`.
    - `thrust_rates`: collective thrust m g (1 + a[0]) and body rates a[1:4] x
      `ControllerGains.max_rate` (8, 8, 3 rad/s).
    NaN/inf or wrongly shaped actions raise `ValueError`; finite values are clipped.

    ## Observation Space
    `Dict` of float32 `Box`es (layout in `sh_gym.contract`):

    | key   | entries | meaning                                      | unit  | range           |
    |-------|---------|----------------------------------------------|-------|-----------------|
    | state | 0-2     | position, world frame                        | m     | [-1000, 1000]   |
    | state | 3-5     | velocity, world frame                        | m/s   | [-50, 50]       |
    | state | 6-9     | attitude quaternion x, y, z, w (body->world) | -     | [-1, 1]         |
    | state | 10-12   | angular velocity, world frame                | rad/s | [-100, 100]     |
    | goal  | 0-2     | goal position minus drone position, world    | m     | [-2000, 2000]   |
    | lidar | 0-(n-1) | range along each fixed body-frame ray        | m     | [0, max_range]  |

    Lidar rays with no hit within `max_range` (8 m) read exactly `max_range`. The
    ray directions are `planner_interface().lidar.directions`;
    `sh_gym.contract.lidar_points` turns an observation into a point cloud.

    ## Rewards
    Sum of named terms, each in `info` as `reward_<name>` (weights: `RewardConfig`):
    `progress` = decrease of the distance to the goal (m) x 1.0; `collision` = -10
    on contact; `out_of_bounds` = -10 (default: the collision penalty) on leaving the
    bounds without a contact; `control` = -0.01 x mean(action^2); `success` = +10 on
    reaching the goal.

    ## Starting State
    At rest at the scenario's start position and yaw, rotors at hover speed.

    ## Episode End
    `terminated` when the drone's centre is within `goal_tolerance` of the goal
    (success), its collision shape touches an obstacle or the floor (any physics
    step), or it leaves the scenario's bounds. `truncated` when the scenario's
    `time_limit` is used up (ceil(time_limit x decision_hz) steps). The time limit
    is applied by the env itself, not by a `TimeLimit` wrapper, because a user's
    scenario file or a `time_limit` kwarg sets it per episode; hence the
    registered ids have `max_episode_steps=None`.

    `info` (a fresh dict every call): `is_success`, `collision`, `out_of_bounds`,
    `min_clearance` (m; distance from the drone's collision shape to the nearest
    obstacle, floor excluded, `inf` in an empty scene; at the end of the step),
    `distance_to_goal` (m), `sim_time` (s), and the reward terms.

    ## Arguments
    - `scenario`: a built-in name (`sh_gym.scenarios.scenario_names()`), a path
      to a JSON scenario file, a dict in that format, or a `ScenarioSpec`.
    - `**scenario_params`: the built-in generator's parameters (e.g. `gap_width`).
    - `render_mode`: None, "rgb_array" (TinyRenderer, headless) or "human" (GUI; raises
      `sh_gym.sim.world.DisplayError`, a RuntimeError, before connecting when there is no
      display). Frames show the goal as a translucent green ball of the goal tolerance's
      radius (visual only: no collision, not seen by the lidar).
    - `camera`: "chase" or "top_down" (rgb_array view); `render_size` (w, h) px.
    - `action_type`: "velocity" or "thrust_rates"; `v_max` (m/s), `yaw_rate_max` (rad/s).
    - `physics_hz` (240), `decision_hz` (10): physics_hz must be an integer multiple.
    - `lidar`: a `sh_gym.sim.lidar.LidarConfig` (default 1024-ray full sphere, 8 m).
    - `reward`: a `RewardConfig`; `airframe`: `QuadrotorParams`; `gains`: `ControllerGains`.

    ## Version History
    - v1: an out-of-bounds penalty (`RewardConfig.out_of_bounds`, by default equal to the
      collision penalty, -10): a PPO policy had learned to leave the flight volume at
      2.3 s (return +0.17 against -10 for a crash). The ids gained a batched
      `vector_entry_point` (`sh_gym.batched`); dynamics and observations are unchanged.
      Later in v1, no bump: Corridor's wall yaws come from libm's atan2, the same on every
      CPU (numpy's, dispatched by CPU, differed in the last bit on 76 of the fixture's 200 seeds).
    - v0: initial release.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | os.PathLike | Mapping | ScenarioSpec = "NarrowGap",
        *,
        render_mode: str | None = None,
        camera: str | CameraView = CameraView.CHASE,
        render_size: tuple[int, int] = (320, 240),
        action_type: str | ActionType = ActionType.VELOCITY,
        v_max: float = 2.0,
        yaw_rate_max: float = 1.0,
        physics_hz: int = 240,
        decision_hz: int = 10,
        lidar: Any = None,
        reward: RewardConfig | None = None,
        airframe: QuadrotorParams | None = None,
        gains: ControllerGains | None = None,
        **scenario_params: Any,
    ) -> None:
        from sh_gym.sim.lidar import Lidar, LidarConfig

        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        ratio = check_rates(physics_hz, decision_hz, v_max, yaw_rate_max)
        self.render_mode = render_mode
        self.camera = CameraView(camera)
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.action_type = ActionType(action_type)
        self.action_scaling = ActionScaling(v_max=float(v_max), yaw_rate_max=float(yaw_rate_max))
        self.physics_hz = float(physics_hz)
        self.decision_hz = float(decision_hz)
        self.substeps = ratio
        self.metadata = {**type(self).metadata, "render_fps": self.decision_hz}
        self.reward_config = reward if reward is not None else RewardConfig()
        self.airframe = airframe if airframe is not None else QuadrotorParams()
        self.gains = gains if gains is not None else ControllerGains()
        self._closed_loop: ClosedLoopModel | None = None
        self.lidar = Lidar(lidar if lidar is not None else LidarConfig())
        self._lidar_spec = self.lidar.spec()
        self._scenario_arg = scenario
        self._scenario_params = dict(scenario_params)
        self._fixed_spec = self._resolve_fixed_scenario()

        self.observation_space = observation_space(
            len(self._lidar_spec.directions), self._lidar_spec.max_range
        )
        self.action_space = action_space()
        self._state_hi = state_high()

        from sh_gym.sim.world import World

        self._world: World | None = World(
            self.airframe,
            self.physics_hz,
            gui=render_mode == "human",
            visual=render_mode is not None,
        )
        dt_phys = 1.0 / self.physics_hz
        self._velocity_ctrl = VelocityController(self.airframe, self.gains, dt_phys)
        self._rate_ctrl = RateController(self.airframe, self.gains)
        self._motors = MotorModel(self.airframe, dt_phys)
        self.spec_scenario: ScenarioSpec | None = None
        self._needs_reset = True
        self._last_frame_time = 0.0

    # ------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """Decision period (s)."""
        return 1.0 / self.decision_hz

    @property
    def closed_loop(self) -> ClosedLoopModel:
        """First-order model of the velocity loop identified for this env's airframe, gains
        and physics and decision rates, with the controller's acceleration envelope
        (`sh_gym.identify.closed_loop_for`: stored for the defaults, else identified once
        per configuration and process)."""
        if self._closed_loop is None:
            # imported here: the env module itself never imports the identification code
            from sh_gym.identify import closed_loop_for

            self._closed_loop = closed_loop_for(
                self.airframe, self.gains, self.physics_hz, self.decision_hz
            )
        return self._closed_loop

    def _resolve_fixed_scenario(self) -> ScenarioSpec | None:
        return resolve_fixed_scenario(self._scenario_arg, self._scenario_params)

    # ------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if isinstance(seed, np.integer):  # e.g. from np.arange: the same integer
            seed = int(seed)
        super().reset(seed=seed)
        if self._fixed_spec is not None:
            spec = self._fixed_spec
        else:
            from sh_gym.scenarios import make_scenario

            spec = make_scenario(self._scenario_arg, self.np_random, **self._scenario_params)
        self.spec_scenario = spec
        self._moving = [
            (i, o.center, o.motion) for i, o in enumerate(spec.obstacles) if o.motion is not None
        ]
        self._goal = np.asarray(spec.goal_position, dtype=float)
        self._bounds_min = np.asarray(spec.bounds_min, dtype=float)
        self._bounds_max = np.asarray(spec.bounds_max, dtype=float)
        self._max_steps = max(1, math.ceil(spec.time_limit * self.decision_hz - 1e-9))
        self._steps = 0
        self._sim_time = 0.0
        self._obstacles_now = tuple(spec.obstacles)

        world = self._require_world()
        world.reset(
            spec.obstacles,
            spec.start_position,
            spec.start_yaw,
            goal=spec.goal_position,
            goal_radius=spec.goal_tolerance,
        )
        self._velocity_ctrl.reset(spec.start_yaw)
        self._motors.reset_hover()
        self._needs_reset = False

        obs = self._get_obs()
        self._distance = float(np.linalg.norm(self._goal - np.asarray(spec.start_position)))
        info = self._base_info(collision=False, out_of_bounds=False, success=False)
        if self.render_mode == "human":
            self._render_human()
        return obs, info

    def step(self, action):
        world = self._require_world()
        if self._needs_reset:
            raise ResetNeededError("DroneNavEnv: call reset() before step()")
        a = self._check_action(action)
        collided = self._simulate(a)
        self._steps += 1
        if self._moving:
            self._obstacles_now = tuple(
                at_time(o, self._sim_time) for o in self.spec_scenario.obstacles
            )
        obs = self._get_obs()
        pos = self._pos
        distance = float(np.linalg.norm(self._goal - self._pos))
        success = (not collided) and distance <= self.spec_scenario.goal_tolerance
        out_of_bounds = bool(np.any(pos < self._bounds_min) or np.any(pos > self._bounds_max))
        reward, terms = self._get_reward(a, distance, collided, out_of_bounds, success)
        self._distance = distance
        terminated = bool(success or collided or out_of_bounds)
        truncated = bool(not terminated and self._steps >= self._max_steps)
        info = self._base_info(collided, out_of_bounds, success, world=world)
        info.update(terms)
        if self.render_mode == "human":
            self._render_human()
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        world = self._require_world()
        w, h = self.render_size
        if self.spec_scenario is None:
            return np.zeros((h, w, 3), dtype=np.uint8)
        eye, target, up = self._camera_pose()
        return world.render(w, h, eye, target, up, fov=camera_fov(self.camera))

    def close(self) -> None:
        if getattr(self, "_world", None) is not None:
            self._world.close()
            self._world = None
        self._needs_reset = True

    # ------------------------------------------------------------ planners
    def planner_interface(self) -> PlannerInterface:
        """Plain data for planners: lidar, agent radius, scaling, model, obstacles now.

        Works before the first `reset()` (a planner may be built on a fresh env, as SB3
        users do): the episode-independent fields (lidar, agent radius, action scaling,
        closed-loop model, decision dt) are always set; the episode's own fields
        (obstacles, goal tolerance, bounds) are those of the fixed scenario if there is
        one, else, until the first reset, no obstacles, NaN goal tolerance and unbounded
        (+/-inf) bounds. Re-read it after each reset (and each step, for moving obstacles).
        """
        spec = self.spec_scenario if self.spec_scenario is not None else self._fixed_spec
        if spec is None:
            inf = float("inf")
            obstacles, tol, lo, hi = (), float("nan"), (-inf,) * 3, (inf,) * 3
        else:
            obstacles = tuple(self._obstacles_now) if self.spec_scenario else tuple(spec.obstacles)
            tol = float(spec.goal_tolerance)
            lo = tuple(float(x) for x in spec.bounds_min)
            hi = tuple(float(x) for x in spec.bounds_max)
        return PlannerInterface(
            lidar=self._lidar_spec,
            agent_radius=self.airframe.agent_radius,
            action_scaling=self.action_scaling,
            closed_loop=self.closed_loop,
            decision_dt=self.dt,
            obstacles=obstacles,
            goal_tolerance=tol,
            bounds_min=lo,
            bounds_max=hi,
        )

    # ------------------------------------------------------------ internals
    def _require_world(self):
        if self._world is None:
            raise EnvClosedError("DroneNavEnv is closed; make a new env")
        return self._world

    def _check_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"action must be 4 numbers, got {action!r}: {exc}") from None
        if a.shape != (4,):
            raise ValueError(f"action must have shape (4,), got {a.shape}: {action!r}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite (no NaN or inf), got {action!r}")
        return np.clip(a, -1.0, 1.0)

    def _simulate(self, a: np.ndarray) -> bool:
        """Run the controller and physics for one decision period; True on contact."""
        world = self._world
        matrix = world.matrix_from_quaternion
        ctrl, motors = self._velocity_ctrl, self._motors
        a = a.tolist()  # Python floats: numpy scalars are slow in the scalar controller
        if self.action_type is ActionType.VELOCITY:
            v_max = self.action_scaling.v_max
            v_cmd = (a[0] * v_max, a[1] * v_max, a[2] * v_max)
            r_cmd = float(a[3]) * self.action_scaling.yaw_rate_max
            thrust = rates = None
        else:
            thrust = self.airframe.mass * GRAVITY * (1.0 + float(a[0]))
            mr = self.gains.max_rate
            rates = (a[1] * mr[0], a[2] * mr[1], a[3] * mr[2])
        dt = 1.0 / self.physics_hz
        moving = self._moving
        moving_idx = [i for i, _, _ in moving]
        collided = False
        for _ in range(self.substeps):
            _, quat, vel, ang = world.drone_state()
            r = matrix(quat)  # row-major body->world
            wb = (
                r[0] * ang[0] + r[3] * ang[1] + r[6] * ang[2],
                r[1] * ang[0] + r[4] * ang[1] + r[7] * ang[2],
                r[2] * ang[0] + r[5] * ang[1] + r[8] * ang[2],
            )
            if thrust is None:
                cmd = ctrl.rotor_thrusts(vel, r, wb, v_cmd, r_cmd)
            else:
                cmd = self._rate_ctrl.rotor_thrusts(wb, thrust, rates)
            thrusts, yaw_torque = motors.step(cmd)
            vb = (
                r[0] * vel[0] + r[3] * vel[1] + r[6] * vel[2],
                r[1] * vel[0] + r[4] * vel[1] + r[7] * vel[2],
                r[2] * vel[0] + r[5] * vel[1] + r[8] * vel[2],
            )
            world.apply_rotor_forces(thrusts, yaw_torque, vb)
            world.step()
            self._sim_time += dt
            if moving:
                world.set_obstacle_centres(moving_idx, self._moving_centres(self._sim_time))
            if world.in_contact():
                collided = True
                break
        return collided

    def _moving_centres(self, t: float) -> list[tuple[float, float, float]]:
        """Centres (m) of the moving obstacles at time `t` (s), as `types.at_time` places them."""
        out = []
        for _, (cx, cy, cz), motion in self._moving:
            dx, dy, dz = motion._offset(t)
            out.append((cx + dx, cy + dy, cz + dz))
        return out

    def _get_obs(self) -> dict[str, np.ndarray]:
        world = self._world
        pos, quat, vel, ang = world.drone_state()
        self._pos = np.asarray(pos, dtype=float)
        state = np.clip(
            np.array(pos + vel + quat + ang, dtype=np.float32), -self._state_hi, self._state_hi
        )
        goal = np.clip((self._goal - self._pos).astype(np.float32), -2 * POS_LIMIT, 2 * POS_LIMIT)
        rot = np.asarray(world.matrix_from_quaternion(quat), dtype=float).reshape(3, 3)
        ranges = self.lidar.scan(
            self._pos,
            rot,
            self._obstacles_now,
            self.np_random,
            client=world.client,
            exclude_body=world.drone,
        )
        lidar = np.clip(np.asarray(ranges, dtype=np.float32), 0.0, self._lidar_spec.max_range)
        return {"state": state, "goal": goal, "lidar": lidar}

    def _get_reward(
        self, a: np.ndarray, distance: float, collided: bool, out_of_bounds: bool, success: bool
    ) -> tuple[float, dict[str, float]]:
        raw = self.reward_config.terms(
            self._distance - distance, collided, out_of_bounds, success, float(np.mean(a * a))
        )
        terms = {k: float(v) for k, v in raw.items()}
        return float(sum(terms.values())), terms

    def _base_info(self, collision: bool, out_of_bounds: bool, success: bool, world=None):
        world = world if world is not None else self._world
        return {
            "is_success": bool(success),
            "collision": bool(collision),
            "out_of_bounds": bool(out_of_bounds),
            "min_clearance": world.clearance(self._pos),
            "distance_to_goal": float(np.linalg.norm(self._goal - self._pos)),
            "sim_time": float(self._sim_time),
        }

    # ------------------------------------------------------------ rendering
    def _camera_pose(self):
        _, quat, _, _ = self._world.drone_state()
        yaw = self._world.client.getEulerFromQuaternion(quat)[2]
        return camera_pose(self.camera, self.spec_scenario, self._pos, yaw, self.render_size)

    def _render_human(self) -> None:
        client = self._world.client
        _, quat, _, _ = self._world.drone_state()
        yaw = math.degrees(client.getEulerFromQuaternion(quat)[2])
        client.resetDebugVisualizerCamera(3.0, yaw - 90.0, -25.0, self._pos.tolist())
        # pace the GUI at real time
        wait = self.dt - (time.perf_counter() - self._last_frame_time)
        if wait > 0:
            time.sleep(wait)
        self._last_frame_time = time.perf_counter()
