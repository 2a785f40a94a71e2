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
