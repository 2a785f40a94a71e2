"""Env misuse (issue 9): each a clear error naming the problem, the env usable after reset.

tests/test_env_api.py already checks step-before-reset, close idempotence and NaN/inf/
wrong-shape actions raising `ValueError`; this adds the Gymnasium error types, seeds of
the wrong type, non-numeric actions, and that the env flies normally afterwards.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sh_gym.envs import DroneNavEnv


@pytest.fixture
def env():
    e = DroneNavEnv(scenario="NarrowGap")
    yield e
    e.close()


def _usable(env, seed=0):
    obs, _ = env.reset(seed=seed)
    ref = DroneNavEnv(scenario="NarrowGap")
    try:
        ref_obs, _ = ref.reset(seed=seed)
        for _ in range(3):
            a = np.array([0.5, 0.0, 0.0, 0.0], np.float32)
            obs, *_ = env.step(a)
            ref_obs, *_ = ref.step(a)
        # bit-identical to a fresh env: the misuse left nothing behind
        np.testing.assert_array_equal(obs["state"], ref_obs["state"])
        np.testing.assert_array_equal(obs["lidar"], ref_obs["lidar"])
    finally:
        ref.close()


def test_step_before_reset_is_reset_needed(env):
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(np.zeros(4, np.float32))
    _usable(env)


def test_step_and_reset_after_close_name_the_closed_env():
    e = DroneNavEnv(scenario="NarrowGap")
    e.reset(seed=0)
    e.close()
    with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
        e.step(np.zeros(4, np.float32))
    with pytest.raises(gym.error.ClosedEnvironmentError, match="closed"):
        e.reset(seed=0)
    with pytest.raises(RuntimeError):  # still a RuntimeError for older callers
        e.step(np.zeros(4, np.float32))


@pytest.mark.parametrize("seed", ["abc", 1.5, -1, [1, 2], object()])
def test_reset_with_a_bad_seed(env, seed):
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    with pytest.raises((TypeError, ValueError, gym.error.Error), match="[Ss]eed"):
        env.reset(seed=seed)
    _usable(env, seed=4)


def test_numpy_integer_seed_is_the_same_seed(env):
    a, _ = env.reset(seed=np.int64(5))
    b, _ = env.reset(seed=5)
    np.testing.assert_array_equal(a["lidar"], b["lidar"])


@pytest.mark.parametrize(
    "action, error, match",
    [
        (np.array([np.nan, 0, 0, 0]), ValueError, "finite"),
        (np.array([0, 0, 0, np.inf]), ValueError, "finite"),
        (np.zeros(5), ValueError, "shape"),
        (np.zeros((1, 4)), ValueError, "shape"),
        (None, ValueError, "shape"),
        (["a", "b", "c", "d"], TypeError, "action"),
        ({"vx": 1.0}, TypeError, "action"),
        ("fast", TypeError, "action"),
    ],
)
def test_bad_action_is_rejected_and_the_episode_goes_on(env, action, error, match):
    env.reset(seed=0)
    before = env.unwrapped._steps, env.unwrapped._sim_time
    with pytest.raises(error, match=match):
        env.step(action)
    assert (env.unwrapped._steps, env.unwrapped._sim_time) == before  # nothing simulated
    obs, *_ = env.step(np.zeros(4, np.float32))
    assert np.all(np.isfinite(obs["state"]))
    _usable(env)
