"""The shield as a Gymnasium ActionWrapper (SB3's env checker, a short PPO run) and the
registered "ppo+shield" / "sac+shield" planners through the harness (issue 20)."""

import gymnasium as gym
import numpy as np
import pytest

import planners
from planners.shield import ShieldError, SHShield, SHShieldWrapper

pytest.importorskip("pybullet")
pytest.importorskip("stable_baselines3")
pytestmark = pytest.mark.rl

WALL = {
    "name": "wall_near",
    "bounds": {"min": [-3.0, -4.0, 0.0], "max": [8.0, 4.0, 3.0]},
    "start": {"position": [0.0, 0.0, 1.5], "yaw": 0.0},
    "goal": {"position": [6.0, 0.0, 1.5], "tolerance": 0.3},
    "time_limit": 3.0,
    "obstacles": [
        {"type": "box", "center": [1.5, 0.0, 1.5], "half_extents": [0.25, 3.0, 1.5], "yaw": 0.0}
    ],
}


def test_the_wrapper_passes_sb3s_env_checker_and_shields_the_actions():
    from stable_baselines3.common.env_checker import check_env

    env = SHShieldWrapper(gym.make("ShGym/Scenario-v1", scenario=WALL))
    check_env(env, warn=True, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    changed = []
    for _ in range(25):  # full speed at a wall 1 m ahead
        obs, _, terminated, truncated, info = env.step(np.array([1.0, 0, 0, 0], np.float32))
        assert set(info["shield"]) == {"delta", "changed", "fallback"}
        changed.append(info["shield"]["changed"])
        assert not info["collision"]
        if terminated or truncated:
            break
    assert any(changed)
    env.close()


def test_ppo_learns_a_few_steps_under_the_shield():
    from stable_baselines3 import PPO

    env = SHShieldWrapper(gym.make("ShGym/Scenario-v1", scenario=WALL))
    model = PPO("MultiInputPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(total_timesteps=64)
    assert model.num_timesteps >= 64
    assert len(env.shield_.records) > 0  # every action went through the shield
    env.close()


def test_the_wrapper_needs_the_velocity_action_space():
    with pytest.raises(ShieldError, match="velocity action space"):
        SHShieldWrapper(gym.make("ShGym/Forest-v1", action_type="thrust_rates"))


def test_the_wrapper_needs_a_reset_first():
    env = SHShieldWrapper(gym.make("ShGym/Scenario-v1", scenario=WALL))
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(4, np.float32))
    env.close()


def test_the_registered_shielded_policy_runs_through_the_harness():
    # (sac+shield is built and stepped by tests/test_planner_contract.py, as every planner)
    name = "ppo+shield"
    from evaluation.rollout import RolloutConfig, clear_cache, run_episode

    res = run_episode("Forest", name, seed=7, config=RolloutConfig(time_limit_s=2.0))
    clear_cache()
    assert res.steps == 20 and not res.collision and res.error == ""
    assert "stage_shield_ms" in res.trajectory and "extra_cpu_shield_ms" in res.trajectory
    assert planners.config_of(name).sh.order == 4  # SH-MPC's fit


def test_an_sb3_model_is_shielded_through_its_predict():
    from stable_baselines3 import PPO

    env = gym.make("ShGym/Scenario-v1", scenario=WALL)
    model = PPO("MultiInputPolicy", env, seed=0)
    shield = SHShield(model, env)
    obs, _ = env.reset(seed=0)
    shield.reset()
    action, state = shield.predict(obs, deterministic=True)
    raw, _ = model.predict(obs, deterministic=True)
    assert state is None and action.shape == (4,)
    np.testing.assert_array_equal(shield.last_record.policy_action, raw)
    env.close()
