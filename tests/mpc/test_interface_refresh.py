"""A planner built in one episode plans with the next episode's data: Corridor's flight bounds
differ per seed, and the harness builds each planner once (after `reset(seed=0)`)."""

import gymnasium as gym
import numpy as np
import pytest

import planners
import sh_gym  # noqa: F401


@pytest.mark.parametrize("name", ["sh-mpc", "ellipsoid-mpc"])
def test_bounds_are_those_of_the_current_episode(name):
    env = gym.make("ShGym/Corridor-v1")
    try:
        env.reset(seed=0)
        planner = planners.make(name, env)
        first = env.unwrapped.planner_interface()
        obs, _ = env.reset(seed=2)
        now = env.unwrapped.planner_interface()
        assert now.bounds_max != first.bounds_max  # the jogs move the corridor per seed
        planner.reset()
        action, _ = planner.predict(obs, episode_start=np.array([True]))
        assert np.all(np.isfinite(action))
        assert planner.interface.bounds_min == now.bounds_min
        assert planner.interface.bounds_max == now.bounds_max
    finally:
        env.close()
