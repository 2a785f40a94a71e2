"""A thin stable-baselines3 `VecEnv` over `DroneNavVectorEnv` (SB3 rejects Gymnasium VectorEnvs).

    from sh_gym.batched.sb3 import SB3VecEnv
    venv = VecMonitor(SB3VecEnv.make("ShGym/Forest-v1", num_envs=64))

SB3's conventions (`stable_baselines3.common.vec_env`): `reset()` returns only the
observations (infos in `reset_infos`); `step_wait()` returns obs, float32 rewards,
dones = terminated | truncated and one info dict per world; a finished world is reset
at once, its last observation in `info["terminal_observation"]` and
`info["TimeLimit.truncated"] = truncated and not terminated`. That is Gymnasium's
SAME_STEP autoreset, so the wrapped env must use it (`make` sets it).

Needs stable-baselines3 (the `rl` extra: `pip install sh-gym[rl]`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        "sh_gym.batched.sb3 needs stable-baselines3: install the 'rl' extra "
        "(pip install 'sh-gym[rl]')"
    ) from exc

from gymnasium.vector import AutoresetMode


class SB3VecEnv(VecEnv):
    """SB3 `VecEnv` view of a `DroneNavVectorEnv` created with SAME_STEP autoreset."""

    def __init__(self, env) -> None:
        if env.metadata.get("autoreset_mode") is not AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3VecEnv needs a vector env with autoreset_mode=same_step, got "
                f"{env.metadata.get('autoreset_mode')!r}; use SB3VecEnv.make(...)"
            )
        self.env = env
        self._actions: np.ndarray | None = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    @classmethod
    def make(cls, env_id: str, num_envs: int, **kwargs: Any) -> SB3VecEnv:
        """`gym.make_vec(env_id, num_envs, vectorization_mode="vector_entry_point",
        autoreset_mode="same_step", **kwargs)` wrapped for SB3."""
        import gymnasium as gym

        import sh_gym  # noqa: F401  (registers the ids)

        env = gym.make_vec(
            env_id,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            autoreset_mode=AutoresetMode.SAME_STEP,
            **kwargs,
        )
        return cls(env)

    # ------------------------------------------------------------ VecEnv API
    def reset(self):
        seeds = self._seeds
        seed = None if all(s is None for s in seeds) else list(seeds)
        if seed is not None and any(s is None for s in seed):
            raise ValueError("SB3VecEnv.seed: seed every world or none")
        obs, infos = self.env.reset(seed=seed)
        self.reset_infos = _split(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
        dones = terminated | truncated
        per_world = _split(infos, self.num_envs)
        if dones.any():
            final = _split(infos["final_info"], self.num_envs)
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = per_world[i]
                per_world[i] = final[i]
                per_world[i]["terminal_observation"] = infos["final_obs"][i]
                per_world[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, per_world

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        fn = getattr(self.env, method_name)
        return [fn(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs


def _split(infos: dict, n: int) -> list[dict[str, Any]]:
    """Gymnasium's dict-of-arrays infos (with `_key` masks) -> one plain dict per world."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, dtype=bool))
        for i in np.flatnonzero(mask):
            v = value[i]
            out[i][key] = v.item() if isinstance(v, np.generic) else v
    return out
