"""Fitting in the lidar's own frame: pair-table erosion, exact SH rotation, rotated fits."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planners.sh import FitStatus, SHFreeSpace, erode_geometric, fibonacci_sphere, real_sh
from planners.sh.basis import sh_rotation
from planners.sh.preprocess import DirectionIndex, NeighbourTable
from planners.sh.synthetic import lidar_pattern, random_clutter, raycast


def scan(seed: int, n: int = 600):
    rng = np.random.default_rng(seed)
    u = fibonacci_sphere(n)
    return u, raycast(random_clutter(rng, n_spheres=6, n_boxes=3, extent=3.0), u, 8.0)


@pytest.mark.parametrize("seed", range(4))
def test_pair_table_erosion_equals_the_kd_tree_erosion(seed):
    u, t = scan(seed)
    t = np.minimum(t, 4.2)
    t[:5] = [0.1, 0.26, 0.3, 0.5, 4.2]  # inside, at and just beyond the table's cone limit
    q = fibonacci_sphere(500)
    for query in (u, q):
        table = NeighbourTable(query, u, np.radians(45.0))
        got = table.erode(t, 0.25, 3.95)
        ref = erode_geometric(DirectionIndex(query), u, t, 0.25, 3.95)
        np.testing.assert_allclose(got, ref, atol=1e-12)


def test_sh_rotation_is_exact_and_composes():
    rng = np.random.default_rng(3)
    R1 = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    R2 = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    c = rng.normal(size=25)
    u = fibonacci_sphere(300)
    # r'(u) = r(R^T u): coefficients rotated by M(R) describe the rotated function.
    np.testing.assert_allclose(
        real_sh(4, u) @ (sh_rotation(4, R1) @ c), real_sh(4, u @ R1) @ c, atol=1e-12
    )
    np.testing.assert_allclose(
        sh_rotation(4, R2 @ R1), sh_rotation(4, R2) @ sh_rotation(4, R1), atol=1e-12
    )
    np.testing.assert_allclose(sh_rotation(4, np.eye(3)), np.eye(25), atol=1e-13)


def test_rotated_fit_is_the_sensor_frame_fit_seen_from_the_world():
    dirs = lidar_pattern(32, 16)
    rng = np.random.default_rng(5)
    ranges = raycast(random_clutter(rng, n_spheres=5, n_boxes=2, extent=3.0), dirs, 8.0)
    R = Rotation.from_rotvec([0.2, -0.3, 0.9]).as_matrix()
    body = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25).fit_directions(dirs, ranges)
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    est.prepare(dirs)
    world = est.fit_directions(dirs, ranges, R)
    assert body.status is FitStatus.OK and world.status is FitStatus.OK
    u = fibonacci_sphere(400)
    np.testing.assert_allclose(world.radius(u @ R.T), body.radius(u), atol=1e-9)
    # The scan the fit used comes back in the world frame, ready for reuse.
    np.testing.assert_allclose(world.scan.directions, dirs @ R.T, atol=1e-12)
    assert est.tables.main.ray_table is not None  # prepare() built the tables


def test_prepared_fit_matches_the_unprepared_fit():
    dirs, ranges = scan(7, 800)
    a = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    b = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    b.prepare(dirs)
    ra, rb = a.fit_directions(dirs, ranges), b.fit_directions(dirs, ranges)
    np.testing.assert_allclose(ra.coefficients, rb.coefficients, atol=1e-8)
    np.testing.assert_allclose(ra.scan.free, rb.scan.free, atol=1e-12)


def test_a_scan_with_invalid_rays_keeps_the_prepared_tables():
    dirs, ranges = scan(8, 500)
    est = SHFreeSpace(order=4, radius=4.2, agent_radius=0.25)
    est.prepare(dirs)
    main = est.tables.main
    bad = ranges.copy()
    bad[3] = np.nan
    assert est.fit_directions(dirs, bad).status is FitStatus.DEGENERATE
    assert est.fit_directions(dirs, ranges).status is FitStatus.OK
    assert est.tables.main is main and main.ray_table is not None
    assert est.tables.main is main
