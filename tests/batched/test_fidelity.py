"""The batched backend flies like the PyBullet env: same scenario, seed and actions.

Closed loop for 10 s (100 decision steps, or to the episode's end). Positions agree to
float32 rounding until the step that ends an episode in a contact, where PyBullet's
contact impulse (not modelled: the episode ends) moves the drone by up to ~1 cm.
`python -m evaluation.backend_fidelity` gives the distribution over more seeds.
"""

from __future__ import annotations

import pytest

from evaluation.backend_fidelity import compare

CASES = [("NarrowGap", 1), ("Forest", 0), ("Dynamic", 2), ("Clutter", 1)]


@pytest.mark.parametrize(("name", "seed"), CASES)
def test_positions_and_episode_end_match_pybullet(name, seed):
    c = compare(f"ShGym/{name}-v1", seed, steps=100)
    assert c.max_position_error <= 0.02
    assert c.max_position_error_before_end <= 1e-5
    assert c.max_lidar_error_before_end <= 1e-4  # float32 ranges of poses 1e-6 m apart
    assert (c.end_pybullet, c.end_step_pybullet) == (c.end_batched, c.end_step_batched)
    # PyBullet's getClosestPoints is approximate (GJK with margins); ours is exact
    assert c.max_clearance_error <= 2e-3


def test_thrust_rates_actions_match_pybullet():
    c = compare("ShGym/NarrowGap-v1", 0, steps=30, action_type="thrust_rates")
    assert c.max_position_error_before_end <= 1e-5
    assert (c.end_pybullet, c.end_step_pybullet) == (c.end_batched, c.end_step_batched)


def test_lidar_noise_is_drawn_as_the_pybullet_env_draws_it():
    import gymnasium as gym
    import numpy as np

    from sh_gym.sim.lidar import LidarConfig

    cfg = LidarConfig(noise_std=0.02, dropout=0.1)
    ref = gym.make("ShGym/Forest-v1", lidar=cfg)
    vec = gym.make_vec("ShGym/Forest-v1", num_envs=2, vectorization_mode="vector_entry_point",
                       lidar=cfg)  # fmt: skip
    o_r, _ = ref.reset(seed=8)
    o_b, _ = vec.reset(seed=7)  # world 1 is seed 8
    np.testing.assert_array_equal(o_r["lidar"], o_b["lidar"][1])
    a = np.float32([0.5, 0, 0, 0])
    o_r, *_ = ref.step(a)
    o_b, *_ = vec.step(np.stack([a, a]))
    np.testing.assert_array_equal(o_r["lidar"], o_b["lidar"][1])


def test_import_sh_gym_loads_no_numba():
    import subprocess
    import sys

    code = "import sys, sh_gym; assert 'numba' not in sys.modules and 'pybullet' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


CAPSULE_SCENARIO = {
    "name": "capsule_gate",
    "bounds": {"min": [-2, -4, 0], "max": [10, 4, 4]},
    "start": {"position": [0, 0, 1.5]},
    "goal": {"position": [8, 0, 1.5], "tolerance": 0.3},
    "time_limit": 10.0,
    "obstacles": [
        {"type": "capsule", "center": [4, 0.3, 1.5], "radius": 0.3, "half_length": 1.0,
         "yaw": 0.4, "tilt": 1.2},
        {"type": "capsule", "center": [6, -1, 1.0], "radius": 0.2, "half_length": 0.8,
         "velocity": [0, 0.6, 0], "path": "bounce", "extent": 1.0},
    ],
}  # fmt: skip


@pytest.mark.parametrize("seed", [1, 2])  # a crash into the tilted capsule; a success
def test_capsules_match_pybullet(seed):
    # (seed 0: PyBullet reports a contact a step before the exact shapes touch, as with
    # other margin-based pairs; see the README's fidelity section)
    c = compare("ShGym/Scenario-v1", seed, steps=100, scenario=CAPSULE_SCENARIO)
    assert c.max_position_error <= 0.02
    assert c.max_position_error_before_end <= 1e-5
    assert c.max_lidar_error_before_end <= 1e-4
    assert (c.end_pybullet, c.end_step_pybullet) == (c.end_batched, c.end_step_batched)
