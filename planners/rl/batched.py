"""The training stack of `wrappers` on the batched backend, vectorised over N worlds.

`BatchedLearningVecEnv` is an SB3 `VecEnvWrapper` over `sh_gym.batched.SB3VecEnv` that
does for all N worlds at once what `LearningEnv(ShapedReward(MixedScenarioEnv(...)))`
does for one: the same encoded observation (`BatchedObservationEncoder`, equal to
`ObservationEncoder` world by world), the same 3D heading-frame action, the same
`RewardConfig` training reward, and `info["episode_stats"]` at each episode end (read by
`train.TrainStats`). The scenario of each episode is drawn per world by the env's
`ScenarioMix` (`sh_gym.batched.mix`).

`evaluate_batched` flies a policy once on each of a list of (scenario, seed) pairs on the
batched backend (world i of scenario s after `reset(seed=[...])` is `DroneNavEnv` of s
after `reset(seed)`), for the learning curve; the reported evaluation stays on PyBullet.

Units: metres, seconds; frames as in `wrappers` (heading frame: world z up, x along yaw).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from planners.rl.config import ObsConfig, RewardConfig
from planners.rl.replay import FailureReplayMix
from planners.rl.wrappers import (
    N_PREVIOUS,
    TRAIN_SEED_LOW,
    ActionDecoder,
    encoded_space,
    near_field_image,
    obs_dim,
    previous_features,
    scale_ranges,
)


def quat_to_matrices(quat: np.ndarray) -> np.ndarray:
    """Rotations (n, 3, 3), body -> world, from quaternions (n, 4) in x, y, z, w order."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def heading_rotations(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R body -> world, Rz heading -> world), each (n, 3, 3): `wrappers.heading_rotation`."""
    rot = quat_to_matrices(quat)
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.zeros_like(rot)
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    return rot, rz


class BatchedObservationEncoder:
    """`wrappers.ObservationEncoder` for a batch: raw obs dict of (n, ...) arrays ->
    (n, `obs_dim(cfg)`) float32, world by world the same vector.

    directions: lidar rays (n_rays, 3), unit, body frame; max_range: m; v_max: m/s.
    bounds_min, bounds_max: (n, 3) m, world frame, every world's flight volume.
    """

    def __init__(
        self, directions: np.ndarray, max_range: float, v_max: float, cfg: ObsConfig
    ) -> None:
        self.cfg = cfg
        self.directions = np.asarray(directions, dtype=float)
        self.max_range, self.v_max = float(max_range), float(v_max)
        self.n_cells = cfg.n_elevation * cfg.n_azimuth
        self.space = encoded_space(cfg)

    @property
    def dim(self) -> int:
        return obs_dim(self.cfg)

    def lidar_images(self, ranges: np.ndarray, quat: np.ndarray) -> np.ndarray:
        """Min-range images (n, n_cells) in m, heading frame."""
        rot, rz = heading_rotations(quat)
        m = np.transpose(rz, (0, 2, 1)) @ rot  # body -> heading, (n, 3, 3)
        x, y, z = (self.directions[None, :, k] for k in range(3))
        # d = directions @ m.T world by world, as three (n, n_rays) sums (einsum is 10x slower)
        d0, d1, d2 = (x * m[:, j, 0, None] + y * m[:, j, 1, None] + z * m[:, j, 2, None]
                      for j in range(3))  # fmt: skip
        c = self.cfg
        band = ((np.clip(d2, -1.0, 1.0) + 1.0) * 0.5 * c.n_elevation).astype(int)
        band = np.minimum(band, c.n_elevation - 1)
        az = np.arctan2(d1, d0)
        sector = ((az + np.pi) * (c.n_azimuth / (2 * np.pi))).astype(int) % c.n_azimuth
        n = len(quat)
        idx = band * c.n_azimuth + sector + (np.arange(n) * self.n_cells)[:, None]
        img = np.full(n * self.n_cells, self.max_range)
        np.minimum.at(img, idx.ravel(), np.asarray(ranges, dtype=float).ravel())
        return img.reshape(n, self.n_cells)

    def scale(self, ranges_m: np.ndarray) -> np.ndarray:
        return scale_ranges(ranges_m, self.max_range, self.cfg)

    def __call__(
        self,
        obs: dict[str, np.ndarray],
        bounds_min: np.ndarray,
        bounds_max: np.ndarray,
        previous_action: np.ndarray | None = None,
    ) -> np.ndarray:
        """previous_action: (n, 3) each world's last policy action, needed with
        `ObsConfig.previous_action` (zeros on an episode's first step)."""
        state = np.asarray(obs["state"], dtype=float)
        quat = state[:, 6:10]
        _, rz = heading_rotations(quat)
        rzt = np.transpose(rz, (0, 2, 1))
        image_m = self.lidar_images(obs["lidar"], quat)
        lidar = self.scale(image_m)
        goal_h = np.einsum("nij,nj->ni", rzt, np.asarray(obs["goal"], dtype=float))
        dist = np.linalg.norm(goal_h, axis=1)
        safe = np.where(dist > 1e-9, dist, 1.0)[:, None]
        direction = np.where((dist > 1e-9)[:, None], goal_h / safe, 0.0)
        g = self.cfg.goal_distance_scale
        vel = np.clip(np.einsum("nij,nj->ni", rzt, state[:, 3:6]) / self.v_max, -2.0, 2.0)
        pos = state[:, 0:3]
        faces = np.concatenate([pos - bounds_min, bounds_max - pos], axis=1)
        faces = np.clip(faces / self.cfg.bounds_margin, 0.0, 1.0)
        prev = previous_features(self.cfg, previous_action, len(state))
        near = near_field_image(self.cfg, image_m)
        goal_d = (np.minimum(dist, g) / g)[:, None]
        out = np.concatenate([lidar, direction, goal_d, vel, faces, prev, near], 1)
        return out.astype(np.float32)


def decode_actions(actions: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Policy actions (n, 3) in [-1, 1], heading frame -> env actions (n, 4), world frame,
    zero yaw rate: `wrappers.ActionDecoder` for a batch."""
    a = np.clip(np.asarray(actions, dtype=float).reshape(-1, 3), -1.0, 1.0)
    _, rz = heading_rotations(quat)
    out = np.zeros((len(a), 4), dtype=np.float32)
    out[:, :3] = np.clip(np.einsum("nij,nj->ni", rz, a), -1.0, 1.0)
    return out


class BatchedLearningVecEnv(VecEnvWrapper):
    """Encoded observations, 3D actions and the shaped reward over an `SB3VecEnv`.

    venv: `sh_gym.batched.sb3.SB3VecEnv` (SAME_STEP autoreset) over a `DroneNavVectorEnv`.
    The reward is `RewardConfig`'s (see `wrappers.ShapedReward`); the env's own reward is
    kept in `info["env_reward"]`. At an episode's end `info["episode_stats"]` holds
    {scenario, env_return, shaped_return, length, is_success, collision} and
    `info["terminal_observation"]` the encoded last observation.
    """

    def __init__(self, venv, obs_cfg: ObsConfig, reward_cfg: RewardConfig) -> None:
        self.vec = venv.env  # the DroneNavVectorEnv
        spec = self.vec.lidar_spec
        self.encoder = BatchedObservationEncoder(
            spec.directions, spec.max_range, self.vec.v_max, obs_cfg
        )
        self.reward_cfg = reward_cfg
        super().__init__(
            venv, observation_space=encoded_space(obs_cfg), action_space=ActionDecoder.space
        )
        n = self.num_envs
        self._raw: dict[str, np.ndarray] | None = None
        self._dist = np.zeros(n)
        self._clearance = np.full(n, np.inf)  # m, each world's clearance after its last step
        self._env_ret, self._shaped_ret = np.zeros(n), np.zeros(n)
        self._len = np.zeros(n, dtype=np.int64)
        self._previous = np.zeros((n, N_PREVIOUS))  # each world's last action
        self._actions = np.zeros((n, N_PREVIOUS))  # the actions being stepped

    def seed(self, seed: int | None = None):
        """Seeds world i with TRAIN_SEED_LOW + seed + i: training worlds come from seeds
        disjoint from the evaluation seeds (below 2**20), as `MixedScenarioEnv`'s do."""
        return self.venv.seed(None if seed is None else TRAIN_SEED_LOW + int(seed))

    def reset(self) -> np.ndarray:
        raw = self.venv.reset()
        self._raw = raw
        self._dist = np.linalg.norm(np.asarray(raw["goal"], dtype=float), axis=1)
        self._clearance = np.full(self.num_envs, np.inf)  # no closing speed on a first step
        self._env_ret[:], self._shaped_ret[:], self._len[:] = 0.0, 0.0, 0
        self._previous[:] = 0.0
        return self.encoder(raw, *self.vec.world_bounds(), self._previous)

    def step_async(self, actions: np.ndarray) -> None:
        if self._raw is None:
            raise RuntimeError("BatchedLearningVecEnv.step_async called before reset")
        self._bounds = self.vec.world_bounds()  # the finishing episodes' bounds
        self._names = self.vec.scenario_names
        self._index = self.vec.scenario_index.copy()
        self._specs = list(self.vec.specs)  # the finishing episodes' scenarios
        self._actions = np.array(actions, dtype=float).reshape(-1, N_PREVIOUS)
        self.venv.step_async(decode_actions(actions, self._raw["state"][:, 6:10]))

    def step_wait(self):
        raw, env_reward, dones, infos = self.venv.step_wait()
        c = self.reward_cfg
        goal = np.asarray(raw["goal"], dtype=float).copy()
        done_idx = np.flatnonzero(dones)
        last = {k: np.array(v, copy=True) for k, v in raw.items()} if len(done_idx) else raw
        for i in done_idx:
            for k, v in infos[i]["terminal_observation"].items():
                last[k][i] = v
            goal[i] = last["goal"][i]
        dist = np.linalg.norm(goal, axis=1)
        clearance = np.array([inf.get("min_clearance", np.inf) for inf in infos], dtype=float)
        success = np.array([bool(inf.get("is_success", False)) for inf in infos])
        collision = np.array([bool(inf.get("collision", False)) for inf in infos])
        terminated = dones & ~np.array([inf.get("TimeLimit.truncated", False) for inf in infos])
        r = c.env_weight * env_reward + c.progress * (self._dist - dist) - c.time_penalty
        r = r - c.safety_penalty(clearance, self._clearance, 1.0 / self.vec.decision_hz)
        r = r + np.where(success, c.success_bonus, 0.0)
        r = r - np.where(~success & terminated, c.failure_penalty, 0.0)
        self._env_ret += env_reward
        self._shaped_ret += r
        self._len += 1
        if len(done_idx):  # only the finished worlds' last observations
            lo, hi = self._bounds
            enc_last = np.zeros((self.num_envs, self.encoder.dim), dtype=np.float32)
            sub = {k: v[done_idx] for k, v in last.items()}
            enc_last[done_idx] = self.encoder(
                sub, lo[done_idx], hi[done_idx], self._actions[done_idx]
            )
        for i, info in enumerate(infos):
            info["env_reward"] = float(env_reward[i])
        for i in done_idx:
            infos[i]["terminal_observation"] = enc_last[i]
            infos[i]["episode_stats"] = {
                "scenario": self._names[self._index[i]],
                "env_return": float(self._env_ret[i]),
                "shaped_return": float(self._shaped_ret[i]),
                "length": int(self._len[i]),
                "is_success": bool(success[i]),
                "collision": bool(collision[i]),
            }
        self._env_ret[done_idx], self._shaped_ret[done_idx], self._len[done_idx] = 0.0, 0.0, 0
        mix = self.vec.scenario_mix
        if isinstance(mix, FailureReplayMix):
            for i in done_idx[collision[done_idx]]:
                mix.record(self._index[i], self._specs[i])
        # the next episodes start from the new first observations
        self._dist = np.linalg.norm(np.asarray(raw["goal"], dtype=float), axis=1)
        self._clearance = np.where(dones, np.inf, clearance)
        self._raw = raw
        self._previous = np.where(dones[:, None], 0.0, self._actions)
        obs = self.encoder(raw, *self.vec.world_bounds(), self._previous)
        return obs, r.astype(np.float32), dones, infos


def make_batched_vec_env(
    scenarios: Sequence[str],
    num_envs: int,
    obs_cfg: ObsConfig,
    reward_cfg: RewardConfig,
    env_kwargs: dict[str, dict[str, Any]] | None = None,
    weights: Sequence[float] | None = None,
    num_threads: int | None = 1,
    contact_margin: float = 0.0,
    failure_replay: float = 0.0,
) -> BatchedLearningVecEnv:
    """`num_envs` worlds drawing from the mix of `scenarios` (names; per-name generator
    parameters in `env_kwargs`), wrapped for SB3 training. `num_threads`: numba threads.
    `contact_margin` (m): training worlds count a distance <= it as a collision
    (`DroneNavVectorEnv`); evaluations stay exact. `failure_replay`: probability that a new
    episode re-flies a recent collision scenario (`replay.FailureReplayMix`; 0: never)."""
    from sh_gym.batched.mix import ScenarioMix
    from sh_gym.batched.sb3 import SB3VecEnv
    from sh_gym.batched.vector_env import DroneNavVectorEnv

    args = (tuple(scenarios), None if weights is None else tuple(weights), dict(env_kwargs or {}))
    mix = FailureReplayMix(*args, replay=failure_replay) if failure_replay else ScenarioMix(*args)
    vec = DroneNavVectorEnv(num_envs, mix, autoreset_mode="same_step", num_threads=num_threads,
                            contact_margin=contact_margin)  # fmt: skip
    return BatchedLearningVecEnv(SB3VecEnv(vec), obs_cfg, reward_cfg)


def evaluate_batched(
    model: Any,
    pairs: Sequence[tuple[str, int]],
    obs_cfg: ObsConfig,
    env_kwargs: dict[str, dict[str, Any]] | None = None,
    num_threads: int | None = 1,
    deterministic: bool = True,
) -> list[dict[str, Any]]:
    """One episode per (scenario, seed) pair on the batched backend, `model.predict` acting;
    returns one dict per pair {scenario, seed, is_success, collision, length, env_return}."""
    from sh_gym.batched.vector_env import DroneNavVectorEnv

    by_name: dict[str, list[int]] = {}
    for name, seed in pairs:
        by_name.setdefault(name, []).append(int(seed))
    out: list[dict[str, Any]] = []
    for name, seeds in by_name.items():
        kwargs = (env_kwargs or {}).get(name, {})
        vec = DroneNavVectorEnv(
            len(seeds), name, autoreset_mode="next_step", num_threads=num_threads, **kwargs
        )
        try:
            out += _fly_once(vec, model, seeds, obs_cfg, deterministic)
        finally:
            vec.close()
        for row in out[-len(seeds) :]:
            row["scenario"] = name
    return out


def _fly_once(vec, model, seeds, obs_cfg, deterministic) -> list[dict[str, Any]]:
    spec = vec.lidar_spec
    enc = BatchedObservationEncoder(spec.directions, spec.max_range, vec.v_max, obs_cfg)
    n = len(seeds)
    raw, _ = vec.reset(seed=list(seeds))
    previous = np.zeros((n, N_PREVIOUS))
    finished = np.zeros(n, dtype=bool)
    rows = [{"seed": s, "is_success": False, "collision": False, "length": 0,
             "env_return": 0.0} for s in seeds]  # fmt: skip
    while not finished.all():
        x = enc(raw, *vec.world_bounds(), previous)
        act, _ = model.predict(x, deterministic=deterministic)
        previous = act  # the encoder clips it
        raw, rew, term, trunc, info = vec.step(decode_actions(act, raw["state"][:, 6:10]))
        live = ~finished
        for i in np.flatnonzero(live):
            rows[i]["length"] += 1
            rows[i]["env_return"] += float(rew[i])
        ended = (term | trunc) & live
        for i in np.flatnonzero(ended):
            rows[i]["is_success"] = bool(info["is_success"][i])
            rows[i]["collision"] = bool(info["collision"][i])
        finished |= ended
    return rows
