"""Gymnasium API of the drone env: spaces, errors, episode ends, determinism, vector envs."""

import math

import gymnasium as gym
import numpy as np
import pytest

import sh_gym
from sh_gym.contract import POS, ClosedLoopModel, PlannerInterface, lidar_points
from sh_gym.envs import DroneNavEnv
from sh_gym.scenarios import scenario_names
from sh_gym.scenarios.types import Box, Motion, ScenarioSpec


def spec_with(**kw):
    base = dict(
        name="test",
        start_position=(0.0, 0.0, 1.5),
        goal_position=(8.0, 0.0, 1.5),
        bounds_min=(-2.0, -3.0, 0.0),
        bounds_max=(10.0, 3.0, 4.0),
        time_limit=20.0,
    )
    base.update(kw)
    return ScenarioSpec(**base)


def fly(env, velocity, steps):
    a = env.action_scaling.to_action(velocity)
    out = None
    for _ in range(steps):
        out = env.step(a)
        if out[2] or out[3]:
            break
    return out


def test_every_builtin_scenario_is_registered():
    ids = {f"ShGym/{n}-v1" for n in scenario_names()} | {"ShGym/Scenario-v1"}
    assert ids == set(sh_gym.ENV_IDS)
    for env_id in ids:
        assert env_id in gym.registry


def test_spaces_and_observation_contents():
    env = gym.make("ShGym/NarrowGap-v1")
    try:
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs)
        assert env.action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
        spec = env.unwrapped.spec_scenario
        np.testing.assert_allclose(obs["state"][POS], spec.start_position, atol=1e-5)
        np.testing.assert_allclose(
            obs["goal"], np.subtract(spec.goal_position, spec.start_position), atol=1e-5
        )
        assert obs["lidar"].dtype == np.float32 and obs["lidar"].max() <= 8.0
        assert env.metadata["render_fps"] == 10
        assert {"is_success", "collision", "min_clearance", "distance_to_goal", "sim_time"} <= set(
            info
        )
    finally:
        env.close()


def test_step_before_reset_and_after_close_raise():
    env = DroneNavEnv(scenario=spec_with())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4, np.float32))
    env.close()
    env.close()  # idempotent
    with pytest.raises(RuntimeError):
        env.reset(seed=0)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan, 0, 0, 0]), "action"),
        (np.array([0, np.inf, 0, 0]), "action"),
        (np.array([0, 0, -np.inf, 0]), "action"),
        (np.zeros(3), "shape"),
        (np.zeros((2, 4)), "shape"),
    ],
)
def test_bad_actions_raise_value_error(action, match):
    env = DroneNavEnv(scenario=spec_with())
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=match):
            env.step(action)
    finally:
        env.close()


def test_physics_rate_must_be_a_multiple_of_the_decision_rate():
    with pytest.raises(ValueError, match="integer multiple"):
        DroneNavEnv(scenario=spec_with(), physics_hz=240, decision_hz=7)
    env = DroneNavEnv(scenario=spec_with(), physics_hz=200, decision_hz=20)
    assert env.substeps == 10 and env.dt == pytest.approx(0.05)
    assert env.metadata["render_fps"] == 20
    env.close()


def test_scenario_kwargs_reach_the_generator():
    env = gym.make("ShGym/NarrowGap-v1", gap_width=0.8)
    try:
        env.reset(seed=0)
        assert env.unwrapped.spec_scenario.metadata["gap_width"] == pytest.approx(0.8)
    finally:
        env.close()
    with pytest.raises((TypeError, ValueError)):
        gym.make("ShGym/NarrowGap-v1", no_such_parameter=1.0)


def test_collision_terminates_with_penalty():
    wall = Box(center=(3.0, 0.0, 2.0), half_extents=(0.2, 2.0, 2.0))
    env = DroneNavEnv(scenario=spec_with(obstacles=(wall,)))
    try:
        env.reset(seed=0)
        clearances = []
        for _ in range(60):
            obs, reward, term, trunc, info = env.step(env.action_scaling.to_action([1.5, 0, 0]))
            clearances.append(info["min_clearance"])
            if term:
                break
        assert term and not trunc and info["collision"] and not info["is_success"]
        assert info["reward_collision"] == -10.0
        # clearance was measured from the collision shape, decreasing to about 0
        assert clearances[0] == pytest.approx(3.0 - 0.2 - 0.19 - 0.0, abs=0.2)
        assert min(clearances) < 0.05
        # the drone's front reached the wall face, not its centre
        assert obs["state"][0] == pytest.approx(2.8 - 0.14, abs=0.06)
    finally:
        env.close()


def test_clearance_is_the_true_distance_of_the_collision_shape():
    box = Box(center=(3.0, 0.0, 1.5), half_extents=(0.5, 0.5, 0.5))
    env = DroneNavEnv(scenario=spec_with(obstacles=(box,), goal_position=(8.0, 2.0, 1.5)))
    try:
        _, info = env.reset(seed=0)
        # yaw 0: the rotor disks reach x = 0.075 + 0.0635; face at x = 2.5
        assert info["min_clearance"] == pytest.approx(2.5 - 0.1385, abs=2e-3)
    finally:
        env.close()


def test_goal_reached_terminates_with_success():
    env = DroneNavEnv(scenario=spec_with(goal_position=(1.0, 0.0, 1.5)))
    try:
        env.reset(seed=0)
        obs, reward, term, trunc, info = fly(env, [1.0, 0, 0], 40)
        assert term and info["is_success"] and not info["collision"]
        assert info["distance_to_goal"] <= 0.3
        assert info["reward_success"] == 10.0
    finally:
        env.close()


def test_leaving_the_bounds_terminates():
    env = DroneNavEnv(scenario=spec_with())
    try:
        env.reset(seed=0)
        obs, reward, term, trunc, info = fly(env, [0, 0, 2.0], 40)
        assert term and info["out_of_bounds"] and not info["is_success"]
        # v1: leaving the flight volume costs the collision penalty
        assert info["reward_out_of_bounds"] == -10.0 and info["reward_collision"] == 0.0
        assert reward < -9.0
    finally:
        env.close()


def test_time_limit_truncates():
    env = DroneNavEnv(scenario=spec_with(time_limit=1.0))
    try:
        env.reset(seed=0)
        for i in range(10):
            obs, reward, term, trunc, info = env.step(np.zeros(4, np.float32))
            assert trunc == (i == 9) and not term
        assert info["sim_time"] == pytest.approx(1.0)
    finally:
        env.close()


def test_reward_terms_add_up_and_info_is_fresh():
    env = DroneNavEnv(scenario=spec_with())
    try:
        _, info0 = env.reset(seed=0)
        _, r1, _, _, info1 = env.step(env.action_scaling.to_action([1.0, 0, 0]))
        _, r2, _, _, info2 = env.step(env.action_scaling.to_action([1.0, 0, 0]))
        for r, info in ((r1, info1), (r2, info2)):
            terms = [v for k, v in info.items() if k.startswith("reward_")]
            assert len(terms) == 5 and r == pytest.approx(sum(terms))
        assert info1 is not info2 and info0 is not info1
        assert info2["reward_progress"] > 0  # flying towards the goal
        assert info2["reward_control"] < 0
    finally:
        env.close()


def test_planner_interface_is_plain_data_at_current_poses():
    mover = Box(
        center=(5.0, 0.0, 1.5), half_extents=(0.2, 0.2, 0.2), motion=Motion(velocity=(0, 0.5, 0))
    )
    env = DroneNavEnv(scenario=spec_with(obstacles=(mover,)))
    try:
        env.reset(seed=0)
        pi = env.planner_interface()
        assert isinstance(pi, PlannerInterface) and isinstance(pi.closed_loop, ClosedLoopModel)
        assert pi.agent_radius == 0.2 and pi.decision_dt == pytest.approx(0.1)
        assert pi.action_scaling.v_max == 2.0 and pi.action_scaling.yaw_rate_max == 1.0
        assert pi.lidar.directions.shape == (1024, 3) and pi.lidar.max_range == 8.0
        np.testing.assert_allclose(np.linalg.norm(pi.lidar.directions, axis=1), 1.0, atol=1e-9)
        assert pi.obstacles[0].center == (5.0, 0.0, 1.5)
        for _ in range(10):  # 1 s
            env.step(np.zeros(4, np.float32))
        moved = env.planner_interface().obstacles[0].center
        assert moved == pytest.approx((5.0, 0.5, 1.5))
        # the physics body moved too: the lidar sees it at its new place
        assert env.unwrapped._world.client.getBasePositionAndOrientation(
            env._world.obstacle_ids[0]
        )[0] == pytest.approx((5.0, 0.5, 1.5))
    finally:
        env.close()


@pytest.mark.parametrize("env_id", sh_gym.ENV_IDS)
def test_determinism_rollout(env_id):
    envs = [gym.make(env_id), gym.make(env_id)]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.6, 0.6, size=(50, 4)).astype(np.float32)
    try:
        traj = []
        for env in envs:
            obs, info = env.reset(seed=42)
            rec = [(obs, info)]
            for a in actions:
                obs, r, term, trunc, info = env.step(a)
                rec.append((obs, info, r, term, trunc))
                if term or trunc:
                    obs, info = env.reset(seed=7)
                    rec.append((obs, info))
            traj.append(rec)
        assert len(traj[0]) == len(traj[1])
        for a, b in zip(*traj, strict=True):
            for k in a[0]:
                assert np.array_equal(a[0][k], b[0][k]), k
            assert a[1] == b[1]
            assert a[2:] == b[2:]
    finally:
        for env in envs:
            env.close()


def test_async_vector_env_steps():
    envs = gym.make_vec("ShGym/NarrowGap-v1", num_envs=2, vectorization_mode="async")
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["lidar"].shape == (2, 1024) and obs["state"].shape == (2, 13)
        for _ in range(5):
            obs, reward, term, trunc, info = envs.step(
                np.tile(np.array([0.5, 0, 0, 0], np.float32), (2, 1))
            )
        assert reward.shape == (2,) and np.all(np.isfinite(reward))
        assert np.all(obs["state"][:, 0] > envs.call("spec_scenario")[0].start_position[0] - 1)
        assert not math.isnan(float(obs["state"].sum()))
    finally:
        envs.close()


def test_lidar_observation_uses_the_body_frame():
    # yawed by +90 deg, the body x axis points along world +y, towards the wall
    wall = Box(center=(0.0, 3.0, 1.5), half_extents=(2.0, 0.1, 1.0))
    env = DroneNavEnv(scenario=spec_with(obstacles=(wall,), start_yaw=math.pi / 2))
    try:
        obs, _ = env.reset(seed=0)
        dirs = env.planner_interface().lidar.directions
        forward = int(np.argmax(dirs[:, 0]))
        backward = int(np.argmin(dirs[:, 0]))
        expected = 2.9 / dirs[forward, 0]  # wall face at y = 2.9, ray slightly off axis
        assert obs["lidar"][forward] == pytest.approx(expected, abs=1e-3)
        assert obs["lidar"][backward] == pytest.approx(8.0)  # nothing behind: max range
        world = lidar_points(obs, env.planner_interface().lidar, frame="world")
        assert world[forward, 1] == pytest.approx(2.9, abs=2e-3)
    finally:
        env.close()


def test_scenario_v0_takes_a_dict_and_rejects_a_malformed_one():
    from sh_gym.scenarios.types import ScenarioError

    scenario = {
        "name": "one_box",
        "bounds": {"min": [-2, -4, 0], "max": [10, 4, 4]},
        "start": {"position": [0, 0, 1.5]},
        "goal": {"position": [8, 0, 1.5], "tolerance": 0.4},
        "time_limit": 2.0,
        "obstacles": [{"type": "box", "center": [4, 2, 1.5], "half_extents": [0.5, 0.5, 1.5]}],
    }
    env = gym.make("ShGym/Scenario-v1", scenario=scenario)
    try:
        env.reset(seed=0)
        pi = env.unwrapped.planner_interface()
        assert pi.goal_tolerance == 0.4 and pi.bounds_max == (10.0, 4.0, 4.0)
        assert pi.obstacles[0].center == (4.0, 2.0, 1.5)
        ends = [env.step(np.zeros(4, np.float32))[3] for _ in range(20)]
        assert ends == [False] * 19 + [True]  # time_limit 2 s at 10 Hz
    finally:
        env.close()
    bad = dict(scenario, goal={"tolerance": 0.3})
    with pytest.raises(ScenarioError, match="goal"):
        gym.make("ShGym/Scenario-v1", scenario=bad)


def test_import_sh_gym_loads_no_simulator():
    import subprocess
    import sys

    code = (
        "import sys, sh_gym, sh_gym.envs, gymnasium as gym; "
        "assert 'ShGym/NarrowGap-v1' in gym.registry; "
        "print('pybullet' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
