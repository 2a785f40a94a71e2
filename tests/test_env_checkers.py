"""Gymnasium's and stable-baselines3's env checkers pass on every registered id, warning-free.

Warnings are turned into errors. The allow-list below holds the only warnings we
accept, each with its reason; it is empty today.
"""

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import sh_gym

# (message regex, reason). Empty: both checkers pass without any warning.
ALLOWED_WARNINGS: list[tuple[str, str]] = []


def _filters():
    warnings.simplefilter("error")
    for pattern, _reason in ALLOWED_WARNINGS:
        warnings.filterwarnings("ignore", message=pattern)


@pytest.mark.parametrize("env_id", sh_gym.ENV_IDS)
def test_gymnasium_check_env(env_id):
    with warnings.catch_warnings():
        _filters()
        env = gym.make(env_id)
        try:
            gym_check_env(env.unwrapped, skip_render_check=True)
        finally:
            env.close()


@pytest.mark.parametrize("env_id", sh_gym.ENV_IDS)
def test_stable_baselines3_check_env(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        _filters()
        env = gym.make(env_id)
        try:
            sb3_checker.check_env(env, warn=True)
        finally:
            env.close()


def test_passive_render_check_for_rgb_array():
    # check_env's own render check builds the env in *every* metadata render mode,
    # including "human" (the PyBullet GUI), which needs a display: the checks above
    # skip it, and the rgb_array mode is checked here with Gymnasium's passive checker.
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    with warnings.catch_warnings():
        _filters()
        env = gym.make("ShGym/NarrowGap-v1", render_mode="rgb_array", render_size=(64, 48))
        try:
            env.reset(seed=0)
            env_render_passive_checker(env.unwrapped)
        finally:
            env.close()
