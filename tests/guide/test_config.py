"""The guide's settings as a planner config section, and the ellipsoid baseline's option."""

import gymnasium as gym
import pytest

import planners
from planners.config import ConfigError, build_config
from planners.guide import GuideConfig
from planners.sh_mpc import SHMPCConfig


def test_the_guide_section_is_off_by_default_and_bad_keys_list_the_valid_ones():
    assert SHMPCConfig().guide == GuideConfig() and not GuideConfig().enabled
    cfg = build_config(SHMPCConfig, {"guide.enabled": True, "guide": {"replan_every": 5}})
    assert cfg.guide.enabled and cfg.guide.replan_every == 5
    assert planners.config_of("sh-mpc-guided").guide.enabled
    with pytest.raises(ConfigError, match="guide.replan_every"):
        build_config(SHMPCConfig, {"guide.replan": 3})
    with pytest.raises(ValueError, match="local_goal.enabled"):
        build_config(SHMPCConfig, {"guide.enabled": True, "local_goal.enabled": False})
    with pytest.raises(ValueError, match="replan_every"):
        GuideConfig(replan_every=0)
    with pytest.raises(ValueError, match="resolution"):
        GuideConfig(resolution=1.0)


def test_ellipsoid_mpc_takes_the_guide_as_an_option():
    env = gym.make("ShGym/BugTrap-v1")
    obs, _ = env.reset(seed=1)
    planner = planners.make("ellipsoid-mpc", env, **{"guide.enabled": True})
    planner.reset()
    for _ in range(3):
        action, _ = planner.predict(obs)
        obs, *_ = env.step(action)
    env.close()
    rec = planner.last_record
    assert rec.info["local_goal_source"] == "guide" and rec.guide_ms > 0
    assert rec.info["guide_path_points"] > 0 and "guide_ms" in rec.timings_ms()
