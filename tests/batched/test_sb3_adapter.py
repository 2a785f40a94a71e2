"""The SB3 VecEnv adapter follows SB3's reset/step/terminal_observation conventions."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

from sh_gym.batched.sb3 import SB3VecEnv  # noqa: E402
from sh_gym.sim.lidar import LidarConfig  # noqa: E402

pytestmark = pytest.mark.rl


def test_adapter_conventions():
    venv = SB3VecEnv.make("ShGym/NarrowGap-v1", num_envs=2, lidar=LidarConfig(n_rays=64),
                          time_limit=0.2)  # fmt: skip
    venv.seed(3)
    obs = venv.reset()
    assert set(obs) == {"state", "goal", "lidar"} and obs["lidar"].shape == (2, 64)
    assert venv.reset_infos[0]["collision"] is False
    act = np.tile(np.float32([1, 0, 0, 0]), (2, 1))
    venv.step(act)
    obs, rew, dones, infos = venv.step(act)
    assert dones.all() and rew.dtype == np.float32
    assert infos[0]["TimeLimit.truncated"] is True
    assert infos[0]["terminal_observation"]["state"][3] > 0.1
    assert "reward_progress" in infos[0]
    assert venv.get_attr("render_mode") == [None, None]


def test_monitor_and_ppo_smoke():
    from stable_baselines3 import PPO

    venv = VecMonitor(SB3VecEnv.make("ShGym/NarrowGap-v1", num_envs=4,
                                     lidar=LidarConfig(n_rays=32)))  # fmt: skip
    model = PPO("MultiInputPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0)
    model.learn(total_timesteps=64)
    assert model.num_timesteps >= 64


def test_needs_same_step_autoreset():
    import gymnasium as gym

    envs = gym.make_vec("ShGym/NarrowGap-v1", num_envs=1, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="same_step"):
        SB3VecEnv(envs)
