"""`SHShieldWrapper`: the SH safety shield as a Gymnasium `ActionWrapper` (for training).

Wrap the sh_gym env itself (below any training wrapper that encodes observations or
decodes actions): every action passed to `step` is replaced by its shielded version,
computed from the latest observation this wrapper returned (`planners.shield.SHShield.
shield`). `info["shield"]` of each step holds the step's delta (action units), whether
the command changed, and the fallback used ("none" when the shield's QP, or the action
itself, was sent).

    env = SHShieldWrapper(gym.make("ShGym/Forest-v1"))
    model = PPO("MultiInputPolicy", env).learn(10_000)   # learns under the shield
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from planners.shield.config import ShieldConfig, ShieldError
from planners.shield.shield import SHShield


class SHShieldWrapper(gym.ActionWrapper):
    """Shield every action of `env` (an sh_gym env, velocity actions). config: a
    `ShieldConfig` or None, dotted overrides on top (`**{"margins.safety": 0.1}`).
    `shield_` is the `SHShield` (its `records`, `last_record`)."""

    def __init__(self, env: gym.Env, config: ShieldConfig | None = None, **overrides: Any):
        super().__init__(env)
        space = env.action_space
        if not (isinstance(space, gym.spaces.Box) and space.shape == (4,)):
            raise ShieldError(
                "SHShieldWrapper needs the velocity action space Box(-1, 1, (4,)) "
                f"(action_type='velocity'), got {space}"
            )
        self.shield_ = SHShield(_Unused(), env, config, **overrides)
        self._obs: dict | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.shield_.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self._obs = obs
        rec = self.shield_.last_record
        info = dict(info)
        info["shield"] = {"delta": rec.delta, "changed": rec.changed, "fallback": rec.fallback}
        return obs, reward, terminated, truncated, info

    def action(self, action):
        if self._obs is None:
            raise gym.error.ResetNeeded("call reset() before step() on SHShieldWrapper")
        return self.shield_.shield(self._obs, np.asarray(action, dtype=np.float32))


class _Unused:
    """The wrapper's shield has no policy of its own: the action comes from `step`."""

    def __call__(self, obs):  # pragma: no cover - never called
        raise RuntimeError("SHShieldWrapper's shield is driven by step(action)")
