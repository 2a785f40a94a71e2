"""The guide in the PyBullet closed loop: SH-MPC with the guide escapes BugTrap, safely.

The simulator is the plant: real lidar, real physics, real solvers. Plain SH-MPC stops inside
the trap on every seed (README); with the map and guide path it flies round the outside.
"""

import gymnasium as gym
import numpy as np
import pytest

import planners

sh_gym = pytest.importorskip("sh_gym")
pytest.importorskip("pybullet")


def rollout(env, planner, seed):
    obs, _ = env.reset(seed=seed)
    planner.reset()
    done, info, ys = False, {}, []
    while not done:
        action, _ = planner.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        ys.append(float(obs["state"][1]))
        done = terminated or truncated
    return info, np.asarray(ys)


def test_guided_sh_mpc_escapes_the_bug_trap_without_collision():
    env = gym.make("ShGym/BugTrap-v1")
    env.reset(seed=0)
    planner = planners.make("sh-mpc-guided", env)
    info, ys = rollout(env, planner, seed=0)
    trap_half = env.unwrapped.spec_scenario.metadata["params"]["trap_width"] / 2
    env.close()
    assert info["is_success"] and not info["collision"], info
    assert np.abs(ys).max() > trap_half  # it went round an arm, not through the trap
    recs = planner.records
    assert any(r.info.get("local_goal_source") == "guide" for r in recs)
    assert all(r.guide_ms > 0 for r in recs)
    searches = sum(bool(r.info["guide_replanned"]) for r in recs)
    assert 1 <= searches < len(recs) / 2  # replans on events, not every step
    assert planner.guide_part.guide.map.occupied.any()
    planner.reset()
    assert not planner.guide_part.guide.map.occupied.any()  # the map goes with the episode
