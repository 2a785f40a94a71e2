"""The SH region certified on the env's own 1024-ray lidar pattern, tolerance 0 (issue 15).

One cloud per static built-in scenario (seed 0), taken where the straight line from the
start toward the goal first comes within 0.6 m of an obstacle (clear by at least 0.35 m):
the scan is the env's exact ray caster along the env's lidar pattern (8 m, no noise), the
truth a 50,000-ray dense cloud from the same point (obstacles and floor). SH-MPC's fit
(order 4, R = 4.2 m, erosion radius 0.25 m = agent radius + safety margin, angular margin
x2.5, the default) must not reach into any obstacle inflated by 0.25 m on 5,000 directions:
tolerance 0.
Without the angular margin the same clouds do violate, so the test can fail.
The full study (260 clouds, several margins) is `benchmarks/env_certificate.py`.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.sh import SHFreeSpace, fibonacci_sphere
from planners.sh.certify import certify, voxel_thin
from sh_gym.scenarios import make_scenario
from sh_gym.scenarios.geometry import min_signed_distance
from sh_gym.sim.lidar import Lidar
from sh_gym.sim.raycast import PrimitiveRaycaster

STATIC = ("NarrowGap", "Corridor", "Window", "Forest", "Clutter", "BugTrap")
R_FIT = 0.25


def _cloud(name: str):
    spec = make_scenario(name, np.random.default_rng(0))
    start, goal = np.asarray(spec.start_position), np.asarray(spec.goal_position)
    line = start + np.linspace(0.0, 1.0, 400)[:, None] * (goal - start)
    clear = min_signed_distance(spec.obstacles, line)
    idx = np.flatnonzero((clear < 0.6) & (clear > 0.35))
    pos = line[idx[0]] if len(idx) else line[len(line) // 3]
    spec_lidar = Lidar().spec()
    caster = PrimitiveRaycaster(spec.obstacles, floor=True)
    ranges = np.minimum(caster.cast(pos, spec_lidar.directions, spec_lidar.max_range), 8.0)
    dense_dirs = fibonacci_sphere(50_000)
    d = caster.cast(pos, dense_dirs, 4.5)  # beyond R + 0.25 m nothing can touch a region
    ok = np.isfinite(d)
    return spec_lidar.directions, ranges, voxel_thin(d[ok, None] * dense_dirs[ok], 0.02)


@pytest.fixture(scope="module")
def clouds():
    return {name: _cloud(name) for name in STATIC}


def _worst(clouds, **options):
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=R_FIT, **options)
    out = {}
    for name, (dirs, ranges, dense) in clouds.items():
        region = est.fit_directions(dirs, ranges)
        out[name] = certify(region, dense, R_FIT, n_directions=5000, tol=0.0).worst_violation
    return out


def test_default_region_is_certified_on_every_static_scenario(clouds):
    worst = _worst(clouds)
    assert all(w <= 0.0 for w in worst.values()), worst


@pytest.mark.slow
def test_without_the_angular_margin_some_region_reaches_into_an_obstacle(clouds):
    worst = _worst(clouds, angular_margin=False)
    assert max(worst.values()) > 0.0, worst


# Poses (world m, quaternion x y z w) where SH-MPC flew with the earlier margin x2 in
# Clutter (benchmarks/env_certificate.py seeds 0-1): the two clouds that decided the
# calibrated default x2.5 (docs/bench/env_certificate/).
CALIBRATION_POSES = {
    ("Clutter", 0, 40): (
        [6.032607555389404, 1.4204143285751343, 1.8626600503921509],
        [-0.04350290820002556, 0.07467249780893326, -0.006616080179810524, 0.9962368011474609],
    ),
    ("Clutter", 1, 16): (
        [2.382915496826172, -0.019493095576763153, 2.567042350769043],
        [-0.06685329973697662, 0.03975774720311165, 0.00229454692453146, 0.9969677329063416],
    ),
}


def _flight_cloud(name: str, seed: int, position, quaternion):
    from sh_gym.contract import quat_to_matrix

    spec = make_scenario(name, np.random.default_rng(seed))
    pos, rot = np.asarray(position), quat_to_matrix(np.asarray(quaternion))
    pattern = Lidar().spec()
    caster = PrimitiveRaycaster(spec.obstacles, floor=True)
    ranges = np.minimum(caster.cast(pos, pattern.directions @ rot.T, pattern.max_range), 8.0)
    dense_dirs = fibonacci_sphere(50_000)
    d = caster.cast(pos, dense_dirs, 4.5)
    ok = np.isfinite(d)
    return pattern.directions, ranges, rot, voxel_thin(d[ok, None] * dense_dirs[ok], 0.02)


@pytest.mark.parametrize("key", sorted(CALIBRATION_POSES))
def test_the_calibrated_margin_is_needed_and_enough_on_the_deciding_clouds(key):
    """Tolerance 0 at the default scale; the earlier x2 reaches into an obstacle inflated
    by 0.25 m on the same scan (so lowering the default fails this test)."""
    name, seed, _ = key
    dirs, ranges, rot, dense = _flight_cloud(name, seed, *CALIBRATION_POSES[key])
    worst = {}
    for scale in (SHFreeSpace().margin_scale, 2.0):
        est = SHFreeSpace(order=4, radius=4.2, agent_radius=R_FIT, margin_scale=scale)
        region = est.fit_directions(dirs, ranges, rot)
        worst[scale] = certify(region, dense, R_FIT, n_directions=10_000, tol=0.0).worst_violation
    assert worst[SHFreeSpace().margin_scale] <= 0.0 < worst[2.0], worst
