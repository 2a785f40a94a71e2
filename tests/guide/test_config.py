"""The guide's settings through the planner configs, and the ellipsoid baseline's option."""

import gymnasium as gym
import pytest

import planners
from planners.ellipsoid_mpc import EllipsoidMPCConfig
from planners.guide import GuideConfig
from planners.sh_mpc import SHMPCConfig


def test_guide_settings_coerce_and_bad_ones_list_the_valid_names():
    assert SHMPCConfig().guide is None  # off by default
    assert SHMPCConfig(guide=True).guide == GuideConfig()
    cfg = EllipsoidMPCConfig(guide={"resolution": 0.15, "replan_every": 5})
    assert cfg.guide.resolution == 0.15 and cfg.guide.replan_every == 5
    with pytest.raises(ValueError, match="valid: .*replan_every"):
        SHMPCConfig(guide={"replan": 3})
    with pytest.raises(ValueError, match="local_goal"):
        SHMPCConfig(guide=True, local_goal=False)
    with pytest.raises(ValueError, match="replan_every"):
        GuideConfig(replan_every=0)
    with pytest.raises(ValueError, match="resolution"):
        GuideConfig(resolution=1.0)


def test_ellipsoid_mpc_takes_the_guide_as_an_option():
    env = gym.make("ShGym/BugTrap-v0")
    obs, _ = env.reset(seed=1)
    planner = planners.make("ellipsoid-mpc", env, guide=True)
    planner.reset()
    for _ in range(3):
        action, _ = planner.predict(obs)
        obs, *_ = env.step(action)
    env.close()
    rec = planner.last_record
    assert rec.info["local_goal_source"] == "guide" and rec.guide_ms > 0
    assert rec.info["guide_path_points"] > 0
