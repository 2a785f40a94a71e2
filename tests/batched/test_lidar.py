"""The batched lidar casts the same ranges as the exact numpy caster of the PyBullet env."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sh_gym import scenarios
from sh_gym.batched.raycast import ray_bins, scan_worlds
from sh_gym.batched.scene import Scene
from sh_gym.scenarios.raycast import PrimitiveRaycaster
from sh_gym.sim.lidar import Lidar, LidarConfig


@pytest.mark.parametrize("name", ["Forest", "Clutter", "Dynamic", "BugTrap"])
def test_same_ranges_at_the_same_pose(name):
    n = 6
    specs = [scenarios.make_scenario(name, np.random.default_rng(i)) for i in range(n)]
    scene = Scene(n)
    for i, s in enumerate(specs):
        scene.set_world(i, s)
    rng = np.random.default_rng(1)
    pos = np.array([s.start_position for s in specs]) + rng.uniform(-1, 1, (n, 3)) * [3, 1, 0.5]
    pos[:, 0] += rng.uniform(0, 6, n)
    quat = Rotation.random(n, random_state=2).as_quat()
    dirs = np.ascontiguousarray(Lidar(LidarConfig()).directions)
    out = np.empty((n, len(dirs)))
    n_obs, okind, _, oc, orot, osz, obr, *_ = scene.arrays()
    bins = ray_bins(dirs)
    scan_worlds(pos, quat, dirs, bins, 8.0, np.ones(n, bool), n_obs, okind, oc, orot, osz, obr,
                out)  # fmt: skip
    hits = 0
    for i in range(n):
        rot = Rotation.from_quat(quat[i]).as_matrix()
        ref = PrimitiveRaycaster(specs[i].obstacles).cast(pos[i], dirs @ rot.T, 8.0)
        np.testing.assert_array_equal(np.isfinite(ref), np.isfinite(out[i]))
        fin = np.isfinite(ref)
        np.testing.assert_allclose(out[i][fin], ref[fin], rtol=0, atol=1e-6)
        hits += fin.sum()
    assert hits > n * 100  # the poses see obstacles and the floor


def test_inactive_worlds_are_not_cast():
    scene = Scene(2)
    spec = scenarios.make_scenario("NarrowGap", np.random.default_rng(0))
    scene.set_world(0, spec)
    scene.set_world(1, spec)
    dirs = np.ascontiguousarray(Lidar(LidarConfig(n_rays=64)).directions)
    out = np.full((2, 64), -1.0)
    pos = np.array([spec.start_position] * 2)
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (2, 1))
    n_obs, okind, _, oc, orot, osz, obr, *_ = scene.arrays()
    scan_worlds(pos, quat, dirs, ray_bins(dirs), 8.0, np.array([True, False]), n_obs, okind, oc,
                orot, osz, obr, out)  # fmt: skip
    assert (out[1] == -1.0).all() and (out[0] > 0).all()
