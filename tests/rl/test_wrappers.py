"""Observation encoding, action decoding, reward shaping and scenario mixing (no torch)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from planners.rl.config import (
    ObsConfig,
    PPOConfig,
    RewardConfig,
    SACConfig,
    config_from_dict,
    config_to_dict,
)
from planners.rl.wrappers import (
    TRAIN_SEED_LOW,
    ActionDecoder,
    MixedScenarioEnv,
    ObservationEncoder,
    ShapedReward,
    eval_pairs,
    make_learning_env,
)
from sh_gym.contract import LidarSpec
from tests.rl.point_env import SCENARIO, PointMassEnv, fibonacci_sphere


def quat_axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[axis * math.sin(angle / 2), math.cos(angle / 2)]


def raw_obs(quat, goal=(1.0, 0.0, 0.0), lidar=None, n=1024, vel=(0.0, 0.0, 0.0)):
    state = np.zeros(13)
    state[0:3] = (0.0, 0.0, 1.0)
    state[3:6] = vel
    state[6:10] = quat
    return {
        "state": state.astype(np.float32),
        "goal": np.asarray(goal, np.float32),
        "lidar": np.full(n, 8.0, np.float32) if lidar is None else lidar,
    }


@pytest.fixture
def encoder():
    iface = PointMassEnv().planner_interface()
    iface = dataclasses.replace(iface, lidar=LidarSpec(fibonacci_sphere(1024), 8.0))
    return ObservationEncoder(iface, ObsConfig(n_elevation=6, n_azimuth=24))


def test_configs_validate_and_round_trip():
    with pytest.raises(ValueError, match="gamma"):
        SACConfig(gamma=1.0)
    with pytest.raises(ValueError, match="lidar_scaling"):
        ObsConfig(lidar_scaling="cubic")
    with pytest.raises(ValueError, match="progress"):
        RewardConfig(progress=-1.0)
    with pytest.raises(ValueError, match="unknown SACConfig field"):
        config_from_dict("sac", {"lerning_rate": 1e-3})
    for algo, cfg in (("sac", SACConfig(batch_size=64)), ("ppo", PPOConfig(n_steps=64))):
        assert config_from_dict(algo, config_to_dict(cfg)) == cfg


def test_every_fibonacci_cell_gets_rays(encoder):
    for angle in (0.0, 0.3, 1.2):
        q = quat_axis_angle([0.2, 0.5, 1.0], angle)
        counts = np.bincount(encoder.cells(q), minlength=encoder.n_cells)
        assert counts.min() >= 2


def test_short_ray_lands_in_its_cell_as_the_minimum(encoder):
    dirs = encoder.directions
    lidar = np.full(len(dirs), 8.0, np.float32)
    i = int(np.argmax(dirs @ np.array([0.0, 1.0, 0.0])))  # the ray closest to body +y
    lidar[i] = 2.0
    out = encoder(raw_obs([0, 0, 0, 1.0], lidar=lidar))
    img = out[: encoder.n_cells].reshape(6, 24)
    band, sector = np.argwhere(img < 1.0)[0]
    assert img[band, sector] == pytest.approx(2.0 / 8.0)
    assert (img < 1.0).sum() == 1
    assert band in (2, 3)  # equator
    assert sector == 18  # azimuth +pi/2 in 24 sectors from -pi


def test_lidar_image_is_gravity_aligned(encoder):
    """Pitching nose-down by 30 deg moves a body-forward hit to elevation -30 deg."""
    dirs = encoder.directions
    lidar = np.full(len(dirs), 8.0, np.float32)
    i = int(np.argmax(dirs @ np.array([1.0, 0.0, 0.0])))
    lidar[i] = 1.0
    q = quat_axis_angle([0, 1, 0], math.radians(30))  # +y rotation tilts x down
    img = encoder(raw_obs(q, lidar=lidar))[: encoder.n_cells].reshape(6, 24)
    band, _ = np.argwhere(img < 1.0)[0]
    assert band == int((math.sin(math.radians(-30)) + 1) / 2 * 6)


def test_goal_and_velocity_in_heading_frame(encoder):
    q = quat_axis_angle([0, 0, 1], math.pi / 2)  # yawed to face world +y
    out = encoder(raw_obs(q, goal=(0.0, 4.0, 0.0), vel=(0.0, 1.0, 0.0)))
    vec = out[encoder.n_cells :]
    np.testing.assert_allclose(vec[0:3], [1.0, 0.0, 0.0], atol=1e-6)
    assert vec[3] == pytest.approx(0.4)  # 4 m / goal_distance_scale 10 m
    np.testing.assert_allclose(vec[4:7], [0.5, 0.0, 0.0], atol=1e-6)  # 1 m/s / v_max 2
    assert encoder.space.contains(out)


def test_log_and_linear_scaling_map_range_to_unit_interval():
    iface = PointMassEnv().planner_interface()
    for scaling in ("linear", "log"):
        enc = ObservationEncoder(iface, ObsConfig(lidar_scaling=scaling))
        s = enc.scale(np.array([0.0, 0.5, 2.0, 8.0, 20.0]))
        assert s[0] == 0.0 and s[-2] == pytest.approx(1.0) and s[-1] == pytest.approx(1.0)
        assert np.all(np.diff(s[:-1]) > 0)
    log = ObservationEncoder(iface, ObsConfig(lidar_scaling="log")).scale(np.array([1.0]))
    assert log[0] > 1.0 / 8.0  # log scaling spends more of [0, 1] on near ranges


def test_decoder_rotates_heading_to_world_and_holds_yaw():
    q = quat_axis_angle([0, 0, 1], math.pi / 2)
    a = ActionDecoder()(np.array([1.0, 0.0, 0.5]), raw_obs(q))
    np.testing.assert_allclose(a, [0.0, 1.0, 0.5, 0.0], atol=1e-6)
    assert a.dtype == np.float32


def test_learning_env_passes_gymnasium_checker():
    env = make_learning_env([SCENARIO])
    check_env(env.unwrapped)
    check_env(env, skip_render_check=True)
    env.close()


def test_learning_env_on_the_real_env_passes_checkers():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make_learning_env(["Forest", "Clutter"])
    check_env(env.unwrapped)
    sb3_check_env(env)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["scenario"] in ("Forest", "Clutter")
    obs, r, *_ = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    assert env.observation_space.contains(obs) and np.isfinite(r)
    env.close()


def test_shaped_reward_matches_its_formula():
    cfg = RewardConfig(progress=2.0, time_penalty=0.1, proximity=0.0, success_bonus=5.0)
    env = ShapedReward(MixedScenarioEnv([SCENARIO]), cfg)
    obs, _ = env.reset(seed=3)
    d0 = float(np.linalg.norm(obs["goal"]))
    obs, r, term, trunc, info = env.step(np.array([1.0, 0, 0, 0], np.float32))
    d1 = float(np.linalg.norm(obs["goal"]))
    assert r == pytest.approx(2.0 * (d0 - d1) - 0.1)
    assert "env_reward" in info
    # fly into the floor: terminated without success costs the failure penalty
    for _ in range(50):
        obs, r, term, trunc, info = env.step(np.array([0, 0, -1.0, 0], np.float32))
        if term:
            break
    assert term and not info["is_success"]
    assert r < -cfg.failure_penalty + 1.0
    assert env.episode_log[-1]["is_success"] is False
    assert info["episode_stats"]["length"] == env.episode_log[-1]["length"]


def test_safety_penalty_charges_fast_approaches_not_slow_ones():
    cfg = RewardConfig(proximity=0.0, closing=2.0, safe_distance=0.5)
    path = np.linspace(0.5, 0.2, 31)  # m: the same approach, 30 steps of 0.1 s ...
    slow = cfg.safety_penalty(path[1:], path[:-1], 0.1).sum()
    fast = cfg.safety_penalty(path[::10][1:], path[::10][:-1], 0.1).sum()  # ... or 3 steps
    assert slow > 0 and fast > 8 * slow  # 10x the speed: about 10x the cost
    # receding, holding still, outside safe_distance, or no previous step: nothing
    after, before = [0.3, 0.3, 0.9, 0.3], [0.2, 0.3, 1.2, np.inf]
    assert cfg.safety_penalty(after, before, 0.1).tolist() == [0] * 4
    # the proximity term alone is the previous formula
    plain = RewardConfig(proximity=0.1)
    assert plain.safety_penalty(0.2, 0.4, 0.1) == pytest.approx(0.1 * 0.6**2, abs=1e-15)
    assert plain.safety_penalty(np.inf, 0.4, 0.1) == 0.0
    with pytest.raises(ValueError, match="closing"):
        RewardConfig(closing=-1.0)


def test_shaped_reward_charges_the_closing_speed_from_info():
    """Two identical episodes, with and without the closing term: the rewards differ by
    closing * closeness * (clearance lost / decision_dt)^2, computed here from the infos."""
    base = RewardConfig(proximity=0.0)
    envs = [ShapedReward(MixedScenarioEnv([SCENARIO]), c)
            for c in (base, dataclasses.replace(base, closing=3.0))]  # fmt: skip
    prev, charged = np.inf, 0.0
    for env in envs:
        env.reset(seed=6)
    # straight at the cylinder (seed 6 puts it 0.09 m off the line)
    for _ in range(40):
        out = [env.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32)) for env in envs]
        (_, r0, term, trunc, info), (_, r1, *_) = out
        c = info["min_clearance"]
        closeness = min(max((0.5 - c) / 0.5, 0.0), 1.0)
        lost = max(prev - c, 0.0) if np.isfinite(prev) else 0.0
        expected = 3.0 * closeness * (lost / 0.1) ** 2
        assert r0 - r1 == pytest.approx(expected, abs=1e-9)
        charged += expected
        prev = c
        if term or trunc:
            break
    assert charged > 0.1  # it did approach the obstacle fast


def test_mixed_env_is_seeded_and_eval_cycle_restarts():
    names = [SCENARIO, "tests.rl.point_env:RLTest/PointMass-v0"]
    a, b = MixedScenarioEnv(names), MixedScenarioEnv(names)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    np.testing.assert_array_equal(oa["goal"], ob["goal"])
    oc, _ = a.reset()
    od, _ = b.reset()
    np.testing.assert_array_equal(oc["goal"], od["goal"])
    pairs = eval_pairs([SCENARIO], [11, 12])
    e = MixedScenarioEnv([SCENARIO], eval_pairs=pairs)
    goals = [e.reset()[0]["goal"].copy() for _ in range(3)]
    np.testing.assert_array_equal(goals[0], goals[2])  # cycle of two
    e.restart_cycle()
    np.testing.assert_array_equal(e.reset()[0]["goal"], goals[0])
    ref = PointMassEnv()
    np.testing.assert_array_equal(ref.reset(seed=11)[0]["goal"], goals[0])
    assert 11 < TRAIN_SEED_LOW
    with pytest.raises(ValueError, match="not in the list"):
        MixedScenarioEnv([SCENARIO], env_kwargs={"Forest": {}})


def test_missing_rl_extra_says_how_to_install(monkeypatch):
    import sys

    import planners

    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import now fails
    with pytest.raises(ImportError, match=r'pip install -e "\.\[rl\]"'):
        planners.make("sac", PointMassEnv())
