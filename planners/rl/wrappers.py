"""Training-side wrappers: observation encoding, action decoding, reward shaping, scenario mixing.

Nothing here changes the env itself: the env's observation, action and reward are the
same for every planner. The learning agent sees them through these wrappers:

- `ObservationEncoder` (pure numpy, also used by the shipped policies at inference):
  the lidar is re-expressed in the gravity-aligned *heading frame* (world z up, x along
  the drone's yaw) and reduced to an (n_elevation, n_azimuth) range image by taking the
  minimum range per cell, then scaled to [0, 1] (linear or log). The goal enters as a
  unit direction and a clipped distance, the velocity divided by v_max (both heading
  frame), and the distances to the flight-volume faces clipped to a margin.
- `ActionDecoder`: the policy outputs a 3D velocity in [-1, 1]^3 in the heading frame;
  it is rotated to the world frame (the env's velocity action) with zero yaw rate: the
  lidar covers the full sphere, so yaw carries no information and is held.
- `ShapedReward`: the training reward of `RewardConfig`, computed from `info` and the
  goal distance; the env reward is kept in `info["env_reward"]`.
- `MixedScenarioEnv`: one episode = one scenario drawn from a list by the env's seed;
  or, with `eval_pairs`, a fixed cycle of (scenario, seed) pairs for evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from planners.rl.config import ObsConfig, RewardConfig
from sh_gym.contract import POS, QUAT, VEL, PlannerInterface, quat_to_matrix

# Training episodes draw child seeds from here; evaluation uses seeds below 2**20, so
# evaluation seeds (the harness's 0..N, EvalCallback's EVAL_SEED_BASE + i) are held out.
TRAIN_SEED_LOW, TRAIN_SEED_HIGH = 2**20, 2**31 - 1
EVAL_SEED_BASE = 100_000  # EvalCallback (model selection); tests/reports use 0..49
N_VEC = 13  # goal direction (3), goal distance (1), velocity (3), bounds distances (6)
N_PREVIOUS = 3  # the previous action, with ObsConfig.previous_action


def obs_dim(cfg: ObsConfig) -> int:
    """Length of the encoded observation for `cfg`."""
    n = cfg.n_elevation * cfg.n_azimuth
    return n + N_VEC + (N_PREVIOUS if cfg.previous_action else 0) + (n if cfg.near_field else 0)


def near_field_image(cfg: ObsConfig, image_m: np.ndarray) -> np.ndarray:
    """The near-field columns, min(range, near_field) / near_field, of min-range images
    (n, n_cells) in metres; (n, 0) with `cfg.near_field` 0."""
    if not cfg.near_field:
        return np.zeros((len(image_m), 0))
    return np.clip(np.asarray(image_m, dtype=float) / cfg.near_field, 0.0, 1.0)


def previous_features(cfg: ObsConfig, previous_action: np.ndarray | None, n: int) -> np.ndarray:
    """The (n, 0 or 3) previous-action columns of an encoding; ValueError if `cfg` needs
    them and none was given (a caller that forgot it would feed the policy zeros)."""
    if not cfg.previous_action:
        return np.zeros((n, 0))
    if previous_action is None:
        raise ValueError(
            "this observation encoding reads the policy's previous action "
            "(ObsConfig.previous_action): pass previous_action, zeros on an episode's first step"
        )
    return np.clip(np.asarray(previous_action, dtype=float).reshape(n, N_PREVIOUS), -1.0, 1.0)


def heading_rotation(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_body_to_world, Rz_heading_to_world) from an x, y, z, w quaternion."""
    rot = quat_to_matrix(quat)
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rot, rz


def encoded_space(cfg: ObsConfig) -> spaces.Box:
    """The Box of `ObservationEncoder`'s output (it depends on the config only)."""
    n = cfg.n_elevation * cfg.n_azimuth
    k = N_PREVIOUS if cfg.previous_action else 0
    m = n if cfg.near_field else 0
    low = np.concatenate([np.zeros(n), -np.ones(3), [0.0], -2 * np.ones(3), np.zeros(6),
                          -np.ones(k), np.zeros(m)])  # fmt: skip
    high = np.concatenate([np.ones(n), np.ones(3), [1.0], 2 * np.ones(3), np.ones(6), np.ones(k),
                           np.ones(m)])  # fmt: skip
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def scale_ranges(ranges_m: np.ndarray, max_range: float, cfg: ObsConfig) -> np.ndarray:
    """Ranges (m, any shape) clipped to [0, max_range] and scaled to [0, 1]: linear, or
    log1p(r / cfg.log_scale) normalised (`cfg.lidar_scaling`). The per-env and the batched
    encoders both use it, so their observations agree."""
    r = np.clip(ranges_m, 0.0, max_range)
    if cfg.lidar_scaling == "linear":
        return r / max_range
    k = cfg.log_scale
    return np.log1p(r / k) / math.log1p(max_range / k)


class ObservationEncoder:
    """Raw env observation dict -> flat float32 vector [lidar image | 13 vector features
    | previous action (3), with `ObsConfig.previous_action` | near-field image, with
    `ObsConfig.near_field`], `obs_dim(cfg)` long.

    Layout: lidar cells row-major (elevation band from down to up, then azimuth sector
    from -pi, counter-clockwise), then goal direction (3), goal distance (1), velocity /
    v_max (3), then distances to the faces min x, min y, min z, max x, max y, max z of
    the flight volume (world axes). Cells no ray falls in read as max range.
    """

    def __init__(self, interface: PlannerInterface, cfg: ObsConfig | None = None) -> None:
        self.cfg = cfg or ObsConfig()
        self.directions = np.asarray(interface.lidar.directions, dtype=float)
        self.max_range = float(interface.lidar.max_range)
        self.v_max = float(interface.action_scaling.v_max)
        self.n_cells = self.cfg.n_elevation * self.cfg.n_azimuth
        self.set_bounds(interface)
        self.space = encoded_space(self.cfg)

    @property
    def dim(self) -> int:
        return obs_dim(self.cfg)

    def set_bounds(self, interface: PlannerInterface) -> None:
        """Refresh the flight-volume bounds (they may change per scenario)."""
        self.bounds_min = np.asarray(interface.bounds_min, dtype=float)
        self.bounds_max = np.asarray(interface.bounds_max, dtype=float)

    def cells(self, quat: np.ndarray) -> np.ndarray:
        """Cell index (n,) of each lidar ray for the drone attitude `quat`."""
        rot, rz = heading_rotation(quat)
        d = self.directions @ (rz.T @ rot).T  # body -> heading frame
        c = self.cfg
        band = ((np.clip(d[:, 2], -1.0, 1.0) + 1.0) * 0.5 * c.n_elevation).astype(int)
        band = np.minimum(band, c.n_elevation - 1)
        az = np.arctan2(d[:, 1], d[:, 0])
        sector = ((az + np.pi) * (c.n_azimuth / (2 * np.pi))).astype(int) % c.n_azimuth
        return band * c.n_azimuth + sector

    def lidar_image(self, ranges: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """Min-range image (n_cells,) in metres, heading frame."""
        img = np.full(self.n_cells, self.max_range)
        np.minimum.at(img, self.cells(quat), np.asarray(ranges, dtype=float))
        return img

    def scale(self, ranges_m: np.ndarray) -> np.ndarray:
        return scale_ranges(ranges_m, self.max_range, self.cfg)

    def __call__(
        self, obs: dict[str, np.ndarray], previous_action: np.ndarray | None = None
    ) -> np.ndarray:
        """previous_action: (3,) the policy's last action, needed with
        `ObsConfig.previous_action` (zeros on an episode's first step)."""
        state = np.asarray(obs["state"], dtype=float)
        _, rz = heading_rotation(state[QUAT])
        image_m = self.lidar_image(obs["lidar"], state[QUAT])
        lidar = self.scale(image_m)
        goal_h = rz.T @ np.asarray(obs["goal"], dtype=float)
        dist = float(np.linalg.norm(goal_h))
        direction = goal_h / dist if dist > 1e-9 else np.zeros(3)
        gscale = self.cfg.goal_distance_scale
        vel = np.clip(rz.T @ state[VEL] / self.v_max, -2.0, 2.0)
        pos = state[POS]
        faces = np.concatenate([pos - self.bounds_min, self.bounds_max - pos])
        faces = np.clip(faces / self.cfg.bounds_margin, 0.0, 1.0)
        prev = previous_features(self.cfg, previous_action, 1)[0]
        near = near_field_image(self.cfg, image_m[None])[0]
        out = np.concatenate(
            [lidar, direction, [min(dist, gscale) / gscale], vel, faces, prev, near]
        )
        return out.astype(np.float32)


class ActionDecoder:
    """Policy action (3,) in [-1, 1], heading-frame velocity -> env action (4,), world frame."""

    space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    def __call__(self, action: np.ndarray, obs: dict[str, np.ndarray]) -> np.ndarray:
        a = np.clip(np.asarray(action, dtype=float).reshape(3), -1.0, 1.0)
        _, rz = heading_rotation(np.asarray(obs["state"], dtype=float)[QUAT])
        out = np.zeros(4, dtype=np.float32)
        out[:3] = np.clip(rz @ a, -1.0, 1.0)
        return out


class LearningEnv(gym.Wrapper):
    """Exposes the encoded Box observation and the 3D heading-frame action to the agent."""

    def __init__(self, env: gym.Env, obs_cfg: ObsConfig | None = None) -> None:
        super().__init__(env)
        self.obs_cfg = obs_cfg or ObsConfig()
        self.encoder: ObservationEncoder | None = (
            None  # built at reset: the env knows its lidar then
        )
        self.decoder = ActionDecoder()
        self.observation_space = encoded_space(self.obs_cfg)
        self.action_space = self.decoder.space
        self._raw: dict[str, np.ndarray] | None = None
        self._previous = np.zeros(N_PREVIOUS)  # the agent's last action (ObsConfig.previous_action)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        raw, info = self.env.reset(seed=seed, options=options)
        iface = self.env.unwrapped.planner_interface()
        if self.encoder is None:
            self.encoder = ObservationEncoder(iface, self.obs_cfg)
        else:
            self.encoder.set_bounds(iface)
        self._raw = raw
        self._previous = np.zeros(N_PREVIOUS)
        return self.encoder(raw, self._previous), info

    def step(self, action):
        if self._raw is None or self.encoder is None:
            raise RuntimeError("LearningEnv.step called before reset")
        raw, reward, terminated, truncated, info = self.env.step(self.decoder(action, self._raw))
        self._raw = raw
        self._previous = np.array(action, dtype=float)  # previous_features clips it
        return self.encoder(raw, self._previous), reward, terminated, truncated, info


class ShapedReward(gym.Wrapper):
    """Replaces the reward by `RewardConfig`'s training reward; keeps a per-episode log.

    `info["env_reward"]` holds the env's own reward. At each episode end the wrapper
    appends {scenario, env_return, shaped_return, length, is_success, collision} to
    `episode_log` (read by the learning-curve writer; `clear_log()` empties it) and
    puts a copy in `info["episode_stats"]`.
    """

    def __init__(self, env: gym.Env, cfg: RewardConfig | None = None) -> None:
        super().__init__(env)
        self.cfg = cfg or RewardConfig()
        self.episode_log: list[dict[str, Any]] = []
        self._dist = 0.0
        self._clearance, self._period = np.inf, 0.1
        self._returns = [0.0, 0.0, 0]

    def clear_log(self) -> None:
        self.episode_log = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._dist = float(np.linalg.norm(obs["goal"]))
        self._clearance = np.inf  # no closing speed on an episode's first step
        self._period = float(self.env.unwrapped.planner_interface().decision_dt)  # s
        self._returns = [0.0, 0.0, 0]
        return obs, info

    def step(self, action):
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        c = self.cfg
        dist = float(np.linalg.norm(obs["goal"]))
        r = c.env_weight * float(env_reward) + c.progress * (self._dist - dist) - c.time_penalty
        self._dist = dist
        clearance = float(info.get("min_clearance", np.inf))
        r -= float(c.safety_penalty(clearance, self._clearance, self._period))
        self._clearance = clearance
        success = bool(info.get("is_success", False))
        if success:
            r += c.success_bonus
        elif terminated:
            r -= c.failure_penalty
        info["env_reward"] = float(env_reward)
        self._returns[0] += float(env_reward)
        self._returns[1] += r
        self._returns[2] += 1
        if terminated or truncated:
            stats = {
                "scenario": info.get("scenario", ""),
                "env_return": self._returns[0],
                "shaped_return": self._returns[1],
                "length": self._returns[2],
                "is_success": success,
                "collision": bool(info.get("collision", False)),
            }
            self.episode_log.append(stats)
            info["episode_stats"] = dict(stats)
        return obs, float(r), terminated, truncated, info


def scenario_id(name: str) -> str:
    """ "Forest" -> "ShGym/Forest-v1"; a full id passes through."""
    return name if "/" in name else f"ShGym/{name}-v1"


class MixedScenarioEnv(gym.Env):
    """One scenario per episode, drawn from `scenarios` by the env's own `np_random`.

    Training mode: reset(seed) seeds this env; each episode draws a scenario index and a
    child seed in [TRAIN_SEED_LOW, TRAIN_SEED_HIGH) (disjoint from evaluation seeds).
    Evaluation mode (`eval_pairs` given): resets walk a fixed cycle of (scenario, seed)
    pairs; `restart_cycle()` goes back to the first. Child envs are made lazily with
    `gym.make(scenario_id(name), **env_kwargs.get(name, {}))`, one per scenario, and
    keep their own `TimeLimit`. `info["scenario"]` names the current scenario.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenarios: Sequence[str],
        env_kwargs: dict[str, dict[str, Any]] | None = None,
        eval_pairs: Sequence[tuple[str, int]] | None = None,
    ) -> None:
        if not scenarios:
            raise ValueError("MixedScenarioEnv needs at least one scenario")
        self.scenarios = list(scenarios)
        self.env_kwargs = dict(env_kwargs or {})
        unknown = sorted(set(self.env_kwargs) - set(self.scenarios))
        if unknown:
            raise ValueError(f"env_kwargs for scenarios not in the list: {', '.join(unknown)}")
        self.eval_pairs = list(eval_pairs) if eval_pairs is not None else None
        self._cycle = 0
        self._envs: dict[str, gym.Env] = {}
        self._current = self._child(self.scenarios[0])
        self.observation_space = self._current.observation_space
        self.action_space = self._current.action_space
        self._name = self.scenarios[0]

    def _child(self, name: str) -> gym.Env:
        if name not in self._envs:
            import sh_gym  # noqa: F401  (registers the ShGym ids; loads no simulator)

            env = gym.make(scenario_id(name), **self.env_kwargs.get(name, {}))
            if self._envs and env.observation_space != self.observation_space:
                raise ValueError(f"scenario {name!r} has a different observation space")
            self._envs[name] = env
        return self._envs[name]

    def restart_cycle(self) -> None:
        self._cycle = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.eval_pairs is not None:
            name, child_seed = self.eval_pairs[self._cycle % len(self.eval_pairs)]
            self._cycle += 1
        else:
            name = self.scenarios[int(self.np_random.integers(len(self.scenarios)))]
            child_seed = int(self.np_random.integers(TRAIN_SEED_LOW, TRAIN_SEED_HIGH))
        self._name = name
        self._current = self._child(name)
        obs, info = self._current.reset(seed=int(child_seed), options=options)
        info["scenario"] = name
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self._current.step(action)
        info["scenario"] = self._name
        return obs, reward, terminated, truncated, info

    def planner_interface(self) -> PlannerInterface:
        return self._current.unwrapped.planner_interface()

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs = {}


def make_learning_env(
    scenarios: Sequence[str],
    obs_cfg: ObsConfig | None = None,
    reward_cfg: RewardConfig | None = None,
    env_kwargs: dict[str, dict[str, Any]] | None = None,
    eval_pairs: Sequence[tuple[str, int]] | None = None,
) -> gym.Env:
    """The full training stack: LearningEnv(ShapedReward(MixedScenarioEnv(...)))."""
    mixed = MixedScenarioEnv(scenarios, env_kwargs=env_kwargs, eval_pairs=eval_pairs)
    return LearningEnv(ShapedReward(mixed, reward_cfg), obs_cfg)


def eval_pairs(scenarios: Sequence[str], seeds: Sequence[int]) -> list[tuple[str, int]]:
    """Every scenario on every seed, interleaved: [(s0, seed0), (s1, seed0), ...]."""
    return [(s, int(seed)) for seed in seeds for s in scenarios]
