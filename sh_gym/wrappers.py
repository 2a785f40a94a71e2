"""Observation wrappers that inject sensor faults, for robustness tests and studies.

`LidarFaults` corrupts `obs["lidar"]` (ranges in metres along the lidar's fixed
body-frame rays) on the way from the env to the agent; the simulation itself is
untouched, so collisions and rewards still follow the true geometry.
"""

from __future__ import annotations

import enum
import math

import gymnasium as gym
import numpy as np


class LidarFaultMode(str, enum.Enum):
    """A whole-scan fault that replaces every range before the per-ray faults apply."""

    ALL_NO_HIT = "all_no_hit"  # every ray reads max_range (a blind sensor reporting "free")
    ALL_MIN_RANGE = "all_min_range"  # every ray reads min_range ("something very close")


class LidarFaults(gym.ObservationWrapper):
    """Corrupt the lidar ranges of a `DroneNavEnv` observation.

    Applied in this order to each scan (a float32 array of n ranges, metres):

    1. `mode` (a `LidarFaultMode` or its string, or None): replace every range by
       `max_range` ("all_no_hit") or by `min_range` ("all_min_range").
    2. `noise_std` (m): Gaussian noise added to the rays that hit (range < max_range),
       then clipped to [min_range, max_range], as the simulated sensor does.
    3. `dropout` (probability per ray): a dropped ray reads `max_range` (no hit).
    4. `nan_fraction`, `inf_fraction` (probability per ray): the ray reads NaN, or +inf.

    Randomness comes from the wrapper's own `np.random.Generator`, never the env's
    `np_random`, so adding faults does not change the episode the env draws.
    `seed` (int or None) seeds it at construction; `reset(seed=s)` re-seeds it from
    `(seed, s)`, so an episode's faults are reproducible given both seeds.
    `max_range` / `min_range` are read from the env's lidar (`env.unwrapped.lidar.spec()`).

    Note: with `nan_fraction` or `inf_fraction` > 0, observations leave
    `observation_space` (its lidar Box is [0, max_range]); the space is left as the
    env declares it on purpose, since the point is to feed an agent what the contract
    forbids. Do not run `gymnasium.utils.env_checker.check_env` on such a wrapper.
    """

    def __init__(
        self,
        env: gym.Env,
        noise_std: float = 0.0,
        dropout: float = 0.0,
        nan_fraction: float = 0.0,
        inf_fraction: float = 0.0,
        mode: LidarFaultMode | str | None = None,
        seed: int | None = None,
    ) -> None:
        super().__init__(env)
        if not isinstance(env.observation_space, gym.spaces.Dict) or (
            "lidar" not in env.observation_space.spaces
        ):
            raise ValueError("LidarFaults needs a Dict observation space with a 'lidar' key")
        if not (math.isfinite(noise_std) and noise_std >= 0.0):
            raise ValueError(f"noise_std must be finite and >= 0 (m), got {noise_std!r}")
        for name, p in (
            ("dropout", dropout),
            ("nan_fraction", nan_fraction),
            ("inf_fraction", inf_fraction),
        ):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {p!r}")
        try:
            self.mode = None if mode is None else LidarFaultMode(mode)
        except ValueError:
            names = [m.value for m in LidarFaultMode]
            raise ValueError(f"mode must be None or one of {names}, got {mode!r}") from None
        if seed is not None and not isinstance(seed, int):
            raise TypeError(f"seed must be an int or None, got {type(seed).__name__}")
        self.noise_std = float(noise_std)
        self.dropout = float(dropout)
        self.nan_fraction = float(nan_fraction)
        self.inf_fraction = float(inf_fraction)
        self._seed = seed
        self.fault_rng = np.random.default_rng(seed)
        spec = env.unwrapped.lidar.spec()
        self.max_range = float(spec.max_range)
        self.min_range = float(spec.min_range)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            base = [] if self._seed is None else [self._seed]
            self.fault_rng = np.random.default_rng([*base, int(seed)])
        return super().reset(seed=seed, options=options)

    def observation(self, observation: dict) -> dict:
        obs = dict(observation)
        obs["lidar"] = self.corrupt(np.asarray(observation["lidar"], dtype=np.float32))
        return obs

    def corrupt(self, ranges: np.ndarray) -> np.ndarray:
        """The faulty copy of one scan `ranges` (n,) m, as float32."""
        return corrupt_ranges(
            ranges,
            self.fault_rng,
            self.max_range,
            self.min_range,
            noise_std=self.noise_std,
            dropout=self.dropout,
            nan_fraction=self.nan_fraction,
            inf_fraction=self.inf_fraction,
            mode=self.mode,
        )


def corrupt_ranges(
    ranges: np.ndarray,
    rng: np.random.Generator,
    max_range: float,
    min_range: float,
    noise_std: float = 0.0,
    dropout: float = 0.0,
    nan_fraction: float = 0.0,
    inf_fraction: float = 0.0,
    mode: LidarFaultMode | None = None,
) -> np.ndarray:
    """A faulty float32 copy of one scan `ranges` (n,) m, in `LidarFaults`' order (mode,
    noise on hits, dropout to max range, NaN, inf), drawing from `rng`. Also used to
    switch faults on mid-flight (`evaluation.faults`)."""
    r = np.array(ranges, dtype=np.float64)
    n = r.shape[0]
    if mode is LidarFaultMode.ALL_NO_HIT:
        r[:] = max_range
    elif mode is LidarFaultMode.ALL_MIN_RANGE:
        r[:] = min_range
    if noise_std > 0.0:
        hit = r < max_range
        noisy = np.clip(r + rng.normal(0.0, noise_std, n), min_range, max_range)
        r = np.where(hit, noisy, r)
    if dropout > 0.0:
        r[rng.random(n) < dropout] = max_range
    if nan_fraction > 0.0:
        r[rng.random(n) < nan_fraction] = np.nan
    if inf_fraction > 0.0:
        r[rng.random(n) < inf_fraction] = np.inf
    return r.astype(np.float32)
