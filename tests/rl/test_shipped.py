"""The shipped checkpoints load through `planners.make`, reach goals, and work with SB3 tools.

The success thresholds are set from what the shipped policies achieved on these seeds
when they were committed (see planners/rl/checkpoints/*.json and the README), a little
below it: a regression test that the learning is real, not a benchmark.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import planners  # noqa: E402
import sh_gym  # noqa: E402, F401
from planners.rl.evaluate import run_episode  # noqa: E402
from planners.rl.loading import CHECKPOINT_DIR  # noqa: E402

pytestmark = pytest.mark.rl

# easy scenario: sparse clutter (half the default density); seeds 0..5 are held out from
# training. When committed, both policies reached the goal on 6 of these 6 seeds (PPO at
# 240k steps, SAC at 90k); SAC did not yet fly through forests at all (see the README).
EASY = ("ShGym/Clutter-v1", {"density": 0.04})
SEEDS = range(6)
MIN_SUCCESSES = {"sac": 5, "ppo": 5}


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_shipped_policy_reaches_the_goal(algo):
    env = gym.make(EASY[0], **EASY[1])
    planner = planners.make(algo, env)
    results = [run_episode(env, planner, seed) for seed in SEEDS]
    env.close()
    successes = sum(r["success"] for r in results)
    assert successes >= MIN_SUCCESSES[algo], results
    assert planner.meta["steps"] > 0 and (CHECKPOINT_DIR / f"{algo}.json").exists()


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_evaluate_policy_runs_on_shipped_policy(algo):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(EASY[0], **EASY[1]))
    planner = planners.make(algo, env)
    mean, std = evaluate_policy(planner, env, n_eval_episodes=2, deterministic=True)
    assert np.isfinite(mean) and np.isfinite(std)
    env.close()


def test_missing_checkpoint_names_the_file(tmp_path):
    env = gym.make(EASY[0], **EASY[1])
    with pytest.raises(FileNotFoundError, match="no sac checkpoint"):
        planners.make("sac", env, path=tmp_path / "nope.zip")
    env.close()
