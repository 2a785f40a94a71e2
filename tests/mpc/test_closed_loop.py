"""SH-MPC in the PyBullet env: through the narrow gap without collision (small CI sample)."""

import gymnasium as gym
import numpy as np
import pytest

import planners

sh_gym = pytest.importorskip("sh_gym")
pytest.importorskip("pybullet")


def make_env(seed: int = 0, noise: float = 0.02):
    from sh_gym.sim.lidar import LidarConfig

    env = gym.make("ShGym/NarrowGap-v1", lidar=LidarConfig(noise_std=noise))
    obs, _ = env.reset(seed=seed)
    return env, obs


def rollout(env, planner, obs):
    planner.reset()
    done, info = False, {}
    while not done:
        action, _ = planner.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info


@pytest.mark.parametrize("seed", [0, 1])
def test_narrow_gap_passes_without_collision(seed):
    env, obs = make_env(seed)
    planner = planners.make("sh-mpc", env)
    info = rollout(env, planner, obs)
    env.close()
    assert not info["collision"] and not info["out_of_bounds"]
    assert info["is_success"], info
    assert all(np.isfinite(r.total_ms) for r in planner.records)


def test_evaluate_policy_runs_the_planner():
    from stable_baselines3.common.evaluation import evaluate_policy

    env, _ = make_env(3)
    planner = planners.make("sh-mpc", env)
    mean, std = evaluate_policy(planner, env, n_eval_episodes=1, deterministic=True)
    env.close()
    assert np.isfinite(mean) and mean > 0  # progress reward: it moved towards the goal


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_narrow_gap_ten_seeds(seed):
    env, obs = make_env(seed)
    info = rollout(env, planners.make("sh-mpc", env), obs)
    env.close()
    assert info["is_success"] and not info["collision"]


WALL_START = {
    "name": "wall_start",
    "bounds": {"min": [-3.0, -3.0, 0.0], "max": [3.0, 6.0, 3.0]},
    "start": {"position": [0.0, 0.0, 1.5], "yaw": 0.0},
    "goal": {"position": [0.0, 4.0, 1.5], "tolerance": 0.3},
    "time_limit": 15.0,
    # Face at x = 0.22: the centre starts 0.22 m off, inside the 0.25 m erosion radius.
    "obstacles": [
        {"type": "box", "center": [0.72, 1.0, 1.5], "half_extents": [0.5, 2.0, 1.5], "yaw": 0.0}
    ],
}


def test_start_inside_the_erosion_radius_escapes_then_reaches_the_goal():
    from sh_gym.sim.lidar import LidarConfig

    env = gym.make("ShGym/Scenario-v1", scenario=WALL_START, lidar=LidarConfig(noise_std=0.02))
    obs, _ = env.reset(seed=0)
    planner = planners.make("sh-mpc", env)
    info = rollout(env, planner, obs)
    env.close()
    first = planner.records[0]
    assert first.fallback == "escape" and first.info["region_status"] == "infeasible"
    assert first.command[0] < 0  # away from the wall
    assert info["is_success"] and not info["collision"], info
