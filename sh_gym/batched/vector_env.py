"""`DroneNavVectorEnv`: N drone-navigation worlds as one native `gymnasium.vector.VectorEnv`.

    envs = gym.make_vec("ShGym/Forest-v1", num_envs=64, vectorization_mode="vector_entry_point")

The same observation, action, reward, termination and info contract as
`sh_gym.envs.DroneNavEnv` (whose docstring is the reference), on the batched backend
(`sh_gym.batched`): world i after `reset(seed=s)` is the scenario, start and trajectory
of `DroneNavEnv` after `reset(seed=s + i)` under the same actions (as
`gymnasium.vector.SyncVectorEnv` seeds its sub-envs). Arrays are batched on the first
axis: obs["state"] (N, 13), obs["goal"] (N, 3), obs["lidar"] (N, n_rays), float32.

Autoreset (`metadata["autoreset_mode"]`, Gymnasium 1.x): NEXT_STEP by default (the step
after a world's episode ended resets it, ignores its action and returns reward 0 with
the reset info); SAME_STEP (`autoreset_mode="same_step"`: reset at once, the last obs in
`info["final_obs"]` and the last info in `info["final_info"]`, as SyncVectorEnv does);
DISABLED (the caller resets with `reset(options={"reset_mask": mask})`). Infos are
dicts of arrays, each key with its `_key` mask.

Autoresets in NEXT_STEP mode draw the next scenarios (the Python generator, each from
its world's own generator) and pack their obstacles into rows (`scene.pack_spec`) in the
calling thread while the numba kernels, which release the GIL, step and observe the other
worlds in a worker thread; the answers are those of doing it in turn (rows of different
worlds are disjoint).

`scenario` may be a `ScenarioMix` (`sh_gym.batched.mix`): each world then draws each
episode's scenario from the mix with its own generator; `scenario_index` (N,) holds the
index into `scenario_names` of every world's current scenario (`set_scenario_mix` changes
the weights of later draws, for a curriculum).

Not supported (a ValueError names them): rendering, the PYBULLET lidar backend.
Lidar noise and dropout are drawn per world from that world's generator, in a Python
loop (slower than the noiseless default).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from sh_gym.batched import params as P
from sh_gym.batched.dynamics import THRUST_RATES, VELOCITY, step_worlds
from sh_gym.batched.mix import ScenarioMix
from sh_gym.batched.observe import observe_worlds
from sh_gym.batched.raycast import ray_bins
from sh_gym.batched.scene import PackedSpec, Scene, pack_spec
from sh_gym.contract import LidarSpec
from sh_gym.envs.config import ActionType, RewardConfig
from sh_gym.envs.spaces import POS_LIMIT, action_space, observation_space, state_high
from sh_gym.scenarios.types import ScenarioSpec
from sh_gym.sim.controller import ControllerGains
from sh_gym.sim.lidar import Backend, LidarConfig, ray_directions
from sh_gym.sim.quadrotor import GRAVITY, QuadrotorParams

_INFO_KEYS = ("is_success", "collision", "out_of_bounds", "min_clearance")


class DroneNavVectorEnv(VectorEnv):
    """N quadrotor navigation worlds stepped together; see the module docstring.

    Args (as `DroneNavEnv`, plus): `num_envs` (N >= 1); `autoreset_mode` ("next_step",
    "same_step", "disabled" or an `AutoresetMode`); `max_episode_steps` (None: each
    scenario's `time_limit`; an int caps it); `num_threads` (numba threads: numba's setting for
    the calling thread, which the env's worker thread follows at each step; None leaves it);
    `contact_margin` (m, >= 0; default 0, PyBullet's rule: a contact is a penetration): an
    obstacle contact (the episode's collision) is a distance <= contact_margin, a margin of
    safety for training. PyBullet's own contact test is approximate for some shape pairs
    (GJK with margins): it reported a contact at +3.8 mm (docs/bench/finetune2/README.md);
    Bullet's default contact-breaking threshold, 0.02 m, bounds such reports. The floor
    test and `min_clearance` stay exact.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | os.PathLike | Mapping | ScenarioSpec | ScenarioMix = "NarrowGap",
        *,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        action_type: str | ActionType = ActionType.VELOCITY,
        v_max: float = 2.0,
        yaw_rate_max: float = 1.0,
        physics_hz: int = 240,
        decision_hz: int = 10,
        lidar: LidarConfig | None = None,
        reward: RewardConfig | None = None,
        airframe: QuadrotorParams | None = None,
        gains: ControllerGains | None = None,
        num_threads: int | None = None,
        contact_margin: float = 0.0,
        **scenario_params: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if render_mode is not None:
            raise ValueError("DroneNavVectorEnv does not render; render_mode must be None")
        mode = _autoreset_mode(autoreset_mode)
        lidar = lidar if lidar is not None else LidarConfig()
        if lidar.backend is not Backend.PRIMITIVES:
            raise ValueError(
                "DroneNavVectorEnv casts rays exactly; LidarConfig.backend must be "
                f"{Backend.PRIMITIVES.value!r}, got {lidar.backend.value!r}"
            )
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1 or None, got {max_episode_steps}")
        if num_threads is not None:
            numba.set_num_threads(int(num_threads))
        # the PyBullet env's own argument checks and scenario resolver (no world is built)
        from sh_gym.envs.drone_env import check_rates, resolve_fixed_scenario

        self.substeps = check_rates(physics_hz, decision_hz, v_max, yaw_rate_max)
        self._scenario, self._scenario_params = scenario, dict(scenario_params)
        self._mix: ScenarioMix | None = None
        if isinstance(scenario, ScenarioMix):
            if scenario_params:
                raise TypeError(
                    f"scenario parameters {sorted(scenario_params)} do not apply to a "
                    "ScenarioMix; give them as ScenarioMix.params"
                )
            self._mix, self._fixed = scenario, None
        else:
            self._fixed = resolve_fixed_scenario(scenario, self._scenario_params)
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode,
                         "render_fps": float(decision_hz)}  # fmt: skip
        self.action_type = ActionType(action_type)
        self.v_max, self.yaw_rate_max = float(v_max), float(yaw_rate_max)
        self.decision_hz = float(decision_hz)
        self.reward_config = reward if reward is not None else RewardConfig()
        self.airframe = airframe if airframe is not None else QuadrotorParams()
        self.gains = gains if gains is not None else ControllerGains()
        self.contact_margin = float(contact_margin)
        self._prm, self._rotors, self._mixer = P.pack(
            self.airframe, self.gains, physics_hz, self.contact_margin
        )
        self.lidar_config = lidar
        self._dirs = np.ascontiguousarray(ray_directions(lidar))
        self._bins = ray_bins(self._dirs)
        self._max_episode_steps = max_episode_steps

        self.single_observation_space = observation_space(len(self._dirs), lidar.max_range)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._state_hi = state_high()

        n = self.num_envs
        self._pos, self._vel = np.zeros((n, 3)), np.zeros((n, 3))
        self._quat, self._ang = np.zeros((n, 4)), np.zeros((n, 3))
        self._quat[:, 3] = 1.0
        self._rotor, self._yaw_des, self._t = np.zeros((n, 4)), np.zeros(n), np.zeros(n)
        self._goal, self._tol = np.zeros((n, 3)), np.zeros(n)
        self._bmin, self._bmax = np.zeros((n, 3)), np.zeros((n, 3))
        self._max_steps, self._steps = np.ones(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self._distance = np.zeros(n)
        self._collided = np.zeros(n, dtype=bool)
        self._ranges = np.zeros((n, len(self._dirs)))
        self._clearance = np.full(n, np.inf)
        self.scene = Scene(n)
        self.scenario_index = np.zeros(n, dtype=np.int64)
        self.specs: list[ScenarioSpec | None] = [None] * n
        self._rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        self._done = np.zeros(n, dtype=bool)
        self._needs_reset = True
        self._closed = False
        self._executor: ThreadPoolExecutor | None = None
        self._overlap_resets = True  # False: draw scenarios after the kernels (profiling)

    # ------------------------------------------------------------ gym API
    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every world (or those in `options["reset_mask"]`); returns (obs, infos).

        `seed`: an int s seeds world i with s + i; a list gives one seed per world.
        """
        self._check_open()
        super().reset(seed=seed if isinstance(seed, (int, np.integer)) else None)
        n = self.num_envs
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
            if mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must have shape ({n},), got {mask.shape}")
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int, None or {n} seeds, got {len(seeds)}")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self._needs_reset:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
            self._reset_world(i)
        self._done[mask] = False
        self._needs_reset = False
        obs = self._get_obs(mask)
        infos = self._infos(np.zeros(n, dtype=bool), np.zeros(n, dtype=bool),
                            np.zeros(n, dtype=bool), None, mask)  # fmt: skip
        return obs, infos

    def step(self, actions):
        """Advance every world one decision step; returns (obs, rewards, terminated,
        truncated, infos) as arrays (N,) and a dict of arrays."""
        self._check_open()
        if self._needs_reset:
            from sh_gym.envs.drone_env import ResetNeededError

            raise ResetNeededError("DroneNavVectorEnv: call reset() before step()")
        a = self._check_actions(actions)
        n = self.num_envs
        resetting = self._done.copy() if self.autoreset_mode is AutoresetMode.NEXT_STEP else None
        active = ~resetting if resetting is not None else np.ones(n, dtype=bool)
        if self.autoreset_mode is AutoresetMode.DISABLED and self._done.any():
            raise ValueError(
                "autoreset_mode=disabled: reset the finished worlds with "
                "reset(options={'reset_mask': mask}) before stepping"
            )
        cmd = self._commands(a)
        mode = VELOCITY if self.action_type is ActionType.VELOCITY else THRUST_RATES
        lidar = np.empty(self._ranges.shape, dtype=np.float32)
        self._clearance = np.full(n, np.inf)
        idx = np.flatnonzero(resetting) if resetting is not None else np.zeros(0, np.int64)
        specs: dict[int, tuple[ScenarioSpec, PackedSpec]] = {}
        if len(idx) and self._fixed is None and self._overlap_resets:
            # The next scenarios are drawn (Python, each from its world's own generator)
            # while the kernels, which release the GIL, step and observe the other worlds.
            # (numba's thread count is per calling thread: the worker takes the caller's)
            threads = numba.get_num_threads()
            job = self._pool().submit(self._advance, cmd, mode, active, lidar, threads)
            try:
                specs = {i: self._next_world(i) for i in idx}
            finally:
                job.result()
        else:
            self._advance(cmd, mode, active, lidar)
        self._steps[active] += 1
        collided = self._collided & active
        distance = np.linalg.norm(self._goal - self._pos, axis=1)
        success = ~collided & (distance <= self._tol)
        oob = np.any(self._pos < self._bmin, axis=1) | np.any(self._pos > self._bmax, axis=1)
        oob &= active
        terms = self.reward_config.terms(
            self._distance - distance, collided, oob, success, np.mean(a * a, axis=1)
        )
        rewards = np.zeros(n)
        for v in terms.values():
            rewards = rewards + v
        self._distance = np.where(active, distance, self._distance)
        terminated = (success | collided | oob) & active
        truncated = ~terminated & (self._steps >= self._max_steps) & active
        for i in idx:
            self._reset_world(i, *specs.get(i, ()))
        if len(idx):
            self._observe(resetting, lidar)
        obs = self._get_obs(np.ones(n, dtype=bool), lidar=lidar)
        infos = self._infos(collided, oob, success, terms, np.ones(n, dtype=bool))
        if resetting is not None:
            for k in terms:
                infos[f"_{k}"] = active.copy()
            rewards[resetting] = 0.0
        done = terminated | truncated
        if self.autoreset_mode is AutoresetMode.SAME_STEP and done.any():
            final_obs = np.full(n, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = {k: v[i].copy() for k, v in obs.items()}
            final_info = {k: v.copy() for k, v in infos.items()}
            for k in list(final_info):
                if not k.startswith("_"):
                    final_info[f"_{k}"] = done.copy()
            for i in np.flatnonzero(done):
                self._reset_world(i)
            obs = self._get_obs(done, obs)
            reset_info = self._infos(np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool),
                                     None, done)  # fmt: skip
            for k in _INFO_KEYS + ("distance_to_goal", "sim_time"):
                infos[k] = np.where(done, reset_info[k], infos[k])
            for k in terms:
                infos[f"_{k}"] = ~done
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        same_step = self.autoreset_mode is AutoresetMode.SAME_STEP
        self._done = np.zeros(n, dtype=bool) if same_step else done
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        self._closed = True
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None

    # ------------------------------------------------------------ plain data for callers
    @property
    def scenario_names(self) -> tuple[str, ...]:
        """Names that `scenario_index` indexes: the mix's names, else the one scenario's."""
        if self._mix is not None:
            return self._mix.names
        if self._fixed is not None:
            return (self._fixed.name,)
        return (str(self._scenario),)

    @property
    def scenario_mix(self) -> ScenarioMix | None:
        """The mix later episodes are drawn from (None: one scenario)."""
        return self._mix

    def set_scenario_mix(self, mix: ScenarioMix) -> None:
        """Draw later episodes from `mix` (same names, in the same order; new weights or
        parameters); worlds in flight keep their scenario."""
        if self._mix is None or tuple(mix.names) != self._mix.names:
            raise ValueError(
                f"set_scenario_mix needs a ScenarioMix over {self.scenario_names}, got "
                f"{getattr(mix, 'names', mix)!r}"
            )
        self._mix = mix

    @property
    def lidar_spec(self) -> LidarSpec:
        """The lidar's rays (body frame, unit vectors) and ranges (m), as `DroneNavEnv`'s."""
        cfg = self.lidar_config
        return LidarSpec(self._dirs.copy(), float(cfg.max_range), float(cfg.min_range))

    def world_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(bounds_min, bounds_max), each (N, 3) in m, world frame: every world's flight
        volume in its current episode (copies)."""
        return self._bmin.copy(), self._bmax.copy()

    # ------------------------------------------------------------ internals
    def _pool(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(1, thread_name_prefix="sh_gym_batched")
        return self._executor

    def _advance(self, cmd, mode, active, lidar, threads: int | None = None) -> None:
        """Physics of the `active` worlds, then their lidar and clearance (no Python work
        on shared state: safe beside `_draw_scenario` of the other worlds), on `threads`
        numba threads (None: this thread's setting)."""
        if threads is not None:
            numba.set_num_threads(threads)
        step_worlds(
            self._prm, self._rotors, self._mixer, self.substeps, mode, cmd, active,
            self._pos, self._vel, self._quat, self._ang, self._rotor, self._yaw_des, self._t,
            *self.scene.arrays(), self._collided,
        )  # fmt: skip
        self._observe(active, lidar)

    def _check_open(self) -> None:
        if self._closed:
            from sh_gym.envs.drone_env import EnvClosedError

            raise EnvClosedError("DroneNavVectorEnv is closed; make a new one")

    def _check_actions(self, actions) -> np.ndarray:
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"actions must be a ({self.num_envs}, 4) array: {exc}") from None
        if a.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("actions must be finite (no NaN or inf)")
        return np.clip(a, -1.0, 1.0)

    def _commands(self, a: np.ndarray) -> np.ndarray:
        cmd = np.empty_like(a)
        if self.action_type is ActionType.VELOCITY:
            cmd[:, :3] = a[:, :3] * self.v_max
            cmd[:, 3] = a[:, 3] * self.yaw_rate_max
        else:
            cmd[:, 0] = self.airframe.mass * GRAVITY * (1.0 + a[:, 0])
            cmd[:, 1:] = a[:, 1:] * np.asarray(self.gains.max_rate)
        return cmd

    def _draw_scenario(self, i: int) -> ScenarioSpec:
        """World i's next scenario, from its own generator."""
        if self._fixed is not None:
            return self._fixed
        if self._mix is not None:
            k, spec = self._mix.draw(self._rngs[i])
            self.scenario_index[i] = k
            return spec
        from sh_gym.scenarios import make_scenario

        return make_scenario(self._scenario, self._rngs[i], **self._scenario_params)

    def _next_world(self, i: int) -> tuple[ScenarioSpec, PackedSpec]:
        """World i's next scenario and its packed obstacles (reads only world i's generator
        and the new spec: safe beside the kernels of the other worlds)."""
        spec = self._draw_scenario(i)
        return spec, pack_spec(spec)

    def _reset_world(
        self, i: int, spec: ScenarioSpec | None = None, packed: PackedSpec | None = None
    ) -> None:
        if spec is None:
            spec, packed = self._next_world(i)
        self.specs[i] = spec
        self.scene.set_world(i, spec, packed)
        self._pos[i] = spec.start_position
        self._vel[i] = 0.0
        self._ang[i] = 0.0
        self._quat[i] = (0.0, 0.0, math.sin(spec.start_yaw / 2), math.cos(spec.start_yaw / 2))
        self._rotor[i] = self._prm[P.HOVER_OMEGA]
        self._yaw_des[i] = float(spec.start_yaw)
        self._t[i] = 0.0
        self._goal[i] = spec.goal_position
        self._tol[i] = spec.goal_tolerance
        self._bmin[i], self._bmax[i] = spec.bounds_min, spec.bounds_max
        steps = max(1, math.ceil(spec.time_limit * self.decision_hz - 1e-9))
        if self._max_episode_steps is not None:
            steps = min(steps, int(self._max_episode_steps))
        self._max_steps[i] = steps
        self._steps[i] = 0
        self._distance[i] = float(np.linalg.norm(self._goal[i] - self._pos[i]))

    def _observe(self, cast: np.ndarray, lidar: np.ndarray) -> None:
        """Cast and measure the worlds in `cast` (ranges, `_clearance`); every world's
        noiseless float32 lidar into `lidar`."""
        cfg = self.lidar_config
        n_obs, okind, _, oc, orot, osz, obr, *_ = self.scene.arrays()
        observe_worlds(self._pos, self._quat, self._dirs, self._bins, cfg.max_range,
                       cfg.min_range, cast, self._prm, self._rotors, n_obs, okind, oc, orot,
                       osz, obr, self._ranges, lidar, self._clearance)  # fmt: skip

    def _get_obs(
        self, mask: np.ndarray, into: dict | None = None, lidar: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Observations of the worlds in `mask` (the others are taken from `into`).

        Casts and measures the clearance (which `_infos` reports) of the worlds in `mask`,
        unless `lidar` comes from `_observe` calls that did.
        """
        cfg = self.lidar_config
        if lidar is None:
            lidar = np.empty(self._ranges.shape, dtype=np.float32)
            self._clearance = np.full(self.num_envs, np.inf)
            self._observe(mask, lidar)
        if cfg.noise_std > 0.0 or cfg.dropout > 0.0:
            raw = self._ranges
            hits = raw <= cfg.max_range
            for i in np.flatnonzero(mask):
                noisy = _noise(np.where(hits[i], raw[i], cfg.max_range), hits[i], cfg,
                               self._rngs[i])  # fmt: skip
                lidar[i] = np.clip(noisy.astype(np.float32), 0.0, np.float32(cfg.max_range))
        state = np.concatenate([self._pos, self._vel, self._quat, self._ang], axis=1)
        state = np.clip(state.astype(np.float32), -self._state_hi, self._state_hi)
        goal = np.clip((self._goal - self._pos).astype(np.float32), -2 * POS_LIMIT, 2 * POS_LIMIT)
        obs = {"state": state, "goal": goal, "lidar": lidar}
        if into is not None:
            obs = {k: np.where(_bcast(mask, v), v, into[k]) for k, v in obs.items()}
        return obs

    def _infos(self, collided, oob, success, terms, mask) -> dict[str, np.ndarray]:
        """Infos of the worlds in `mask`, after `_get_obs(mask)` measured their clearance."""
        info = {
            "is_success": success.copy(),
            "collision": collided.copy(),
            "out_of_bounds": oob.copy(),
            "min_clearance": self._clearance,
            "distance_to_goal": np.linalg.norm(self._goal - self._pos, axis=1),
            "sim_time": self._t.copy(),
        }
        if terms is not None:
            n = self.num_envs
            info.update({k: np.broadcast_to(v, (n,)).astype(float) for k, v in terms.items()})
        out = {}
        for k, v in info.items():
            out[k], out[f"_{k}"] = v, mask.copy()
        return out


def _autoreset_mode(value) -> AutoresetMode:
    """An `AutoresetMode` from the enum, its value ("NextStep") or its name ("next_step")."""
    if isinstance(value, AutoresetMode):
        return value
    for m in AutoresetMode:
        if value in (m.value, m.name, m.name.lower()):
            return m
    valid = [m.name.lower() for m in AutoresetMode]
    raise ValueError(f"autoreset_mode must be one of {valid}, got {value!r}")


def _bcast(mask: np.ndarray, like: np.ndarray) -> np.ndarray:
    return mask.reshape((-1,) + (1,) * (like.ndim - 1))


def _noise(ranges, hits, cfg: LidarConfig, rng: np.random.Generator) -> np.ndarray:
    """Noise and dropout on one world's ranges, drawn as `Lidar.scan` draws them."""
    if cfg.noise_std > 0.0:
        ranges = np.where(hits, ranges + rng.normal(0.0, cfg.noise_std, size=len(ranges)), ranges)
    ranges = np.where(hits, np.clip(ranges, cfg.min_range, cfg.max_range), cfg.max_range)
    if cfg.dropout > 0.0:
        ranges = np.where(rng.random(len(ranges)) < cfg.dropout, cfg.max_range, ranges)
    return ranges
