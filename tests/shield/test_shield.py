"""The SH safety shield with the PyBullet env as the plant (issue 20).

A policy that flies straight at a wall at full speed is stopped before it; without the
braking segment (terminal="none", the mutation) the same shield lets it hit the wall; a
command that is already safe passes unchanged; bad input raises a clear error.
"""

import gymnasium as gym
import numpy as np
import pytest

import planners
from planners.config import ConfigError
from planners.shield import ShieldConfig, ShieldError, SHShield
from sh_gym.contract import POS, VEL

pytest.importorskip("pybullet")

WALL_X = 3.25  # the wall's face (m)
WALL_AHEAD = {
    "name": "wall_ahead",
    "bounds": {"min": [-3.0, -4.0, 0.0], "max": [8.0, 4.0, 3.0]},
    "start": {"position": [0.0, 0.0, 1.5], "yaw": 0.0},
    "goal": {"position": [6.0, 0.0, 1.5], "tolerance": 0.3},
    "time_limit": 4.0,
    "obstacles": [
        {"type": "box", "center": [3.5, 0.0, 1.5], "half_extents": [0.25, 3.0, 1.5], "yaw": 0.0}
    ],
}
OPEN = {
    "name": "open",
    "bounds": {"min": [-30.0, -30.0, 0.0], "max": [30.0, 30.0, 30.0]},
    "start": {"position": [0.0, 0.0, 15.0], "yaw": 0.0},
    "goal": {"position": [20.0, 0.0, 15.0], "tolerance": 0.3},
    "time_limit": 4.0,
    "obstacles": [],
}


def full_speed_ahead(obs):
    """A policy that ignores the lidar: +x at v_max."""
    return np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)


def fly(env, planner, seed=0):
    obs, _ = env.reset(seed=seed)
    planner.reset()
    done, info, clearance, x_max = False, {}, np.inf, -np.inf
    while not done:
        action, _ = planner.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        clearance = min(clearance, info["min_clearance"])
        x_max = max(x_max, float(obs["state"][POS][0]))
        done = terminated or truncated
    return obs, info, clearance, x_max


def test_a_policy_flying_at_a_wall_is_stopped_before_it():
    env = gym.make("ShGym/Scenario-v1", scenario=WALL_AHEAD)
    shield = SHShield(full_speed_ahead, env)
    obs, info, clearance, x_max = fly(env, shield)
    env.close()
    assert not info["collision"] and clearance > 0.0, (info, clearance)
    assert not info["is_success"]
    r = shield.interface.agent_radius
    # it went towards the wall and stopped in front of it, short of the erosion radius
    assert 2.5 < float(obs["state"][POS][0]) and x_max < WALL_X - r
    assert float(obs["state"][VEL][0]) < 0.35  # not flying at the wall (at most: escaping)
    recs = shield.records
    assert recs[0].status == "pass" and not recs[0].changed  # far away: unchanged
    assert sum(r.changed for r in recs) > len(recs) // 2  # near the wall: held back
    assert all(np.all(np.abs(r.action) <= 1.0) for r in recs)
    assert all(
        set(r.timings_ms()) == {"policy_ms", "perception_ms", "shield_ms", "total_ms"} for r in recs
    )


def test_without_the_braking_segment_the_policy_hits_the_wall():
    # the mutation the wall test must catch: only the 0.1 s hold is checked
    env = gym.make("ShGym/Scenario-v1", scenario=WALL_AHEAD)
    shield = SHShield(full_speed_ahead, env, terminal="none")
    _, info, _, _ = fly(env, shield)
    env.close()
    assert info["collision"]


def test_a_safe_command_passes_unchanged():
    env = gym.make("ShGym/Scenario-v1", scenario=OPEN)
    rng = np.random.default_rng(0)
    sent = []

    def wander(obs):
        a = rng.uniform(-1.0, 1.0, size=4).astype(np.float32)
        a[2] *= 0.2  # well clear of the floor, 15 m below
        sent.append(a.copy())
        return a

    shield = SHShield(wander, env)
    obs, _ = env.reset(seed=0)
    shield.reset()
    for _ in range(30):
        action, _ = shield.predict(obs)
        np.testing.assert_allclose(action, sent[-1], rtol=0, atol=1e-9)
        assert shield.last_record.status == "pass" and shield.last_record.delta == 0.0
        obs, *_ = env.step(action)
    env.close()


def test_bad_input_raises_clear_errors():
    env = gym.make("ShGym/Scenario-v1", scenario=OPEN)
    with pytest.raises(ShieldError, match="policy must have SB3's predict"):
        SHShield(42, env)
    with pytest.raises(ShieldError, match="env must be an sh_gym env"):
        SHShield(full_speed_ahead, object())
    with pytest.raises(ValueError, match=r"terminal must be one of \['brake', 'none'\]"):
        ShieldConfig(terminal="rest")
    with pytest.raises(ValueError, match="brake_samples must be an integer >= 1"):
        SHShield(full_speed_ahead, env, brake_samples=0)
    with pytest.raises(ConfigError, match="margin"):
        planners.make("ppo+shield", env, **{"margin": 0.1})
    shield = SHShield(lambda obs: np.zeros(3, dtype=np.float32), env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ShieldError, match="must have 4 components"):
        shield.predict(obs)
    env.close()


def test_a_nonfinite_policy_action_is_replaced_by_checked_braking():
    env = gym.make("ShGym/Scenario-v1", scenario=OPEN)
    shield = SHShield(lambda obs: np.full(4, np.nan, dtype=np.float32), env)
    obs, _ = env.reset(seed=0)
    shield.reset()
    action, _ = shield.predict(obs)
    env.close()
    rec = shield.last_record
    assert np.all(np.isfinite(action[:3])) and np.all(action[:3] == 0.0)
    assert rec.fell_back and rec.fallback in ("stop", "plan-tail") and "not finite" in rec.error


def test_the_shield_is_also_planners_sh_shshield():
    import planners.sh

    assert planners.sh.SHShield is SHShield
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        planners.sh.nope  # noqa: B018
