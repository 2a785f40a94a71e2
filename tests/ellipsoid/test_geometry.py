"""Bounding ellipsoids contain their obstacles; polytopes contain their ellipsoids."""

from __future__ import annotations

import numpy as np
import pytest

from planners.ellipsoid.geometry import (
    CYLINDER_LATERAL,
    Ellipsoid,
    box_ellipsoid,
    cylinder_ellipsoid,
    face_directions,
    fit_box,
    polytope_faces,
    sphere_ellipsoid,
    yaw_matrix,
)
from planners.ellipsoid.sources import (
    LidarClustering,
    euclidean_clusters,
    lidar_ellipsoids,
    nearest,
)

RNG = np.random.default_rng(7)


def _unit(n):
    v = RNG.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _in_box(n, c, h, yaw):
    local = RNG.uniform(-1, 1, size=(n, 3)) * h
    return local @ yaw_matrix(yaw).T + c


def _in_cylinder(n, c, rho, height):
    r = rho * np.sqrt(RNG.uniform(0, 1, n))
    t = RNG.uniform(0, 2 * np.pi, n)
    z = RNG.uniform(-height / 2, height / 2, n)
    return np.stack([r * np.cos(t), r * np.sin(t), z], axis=1) + c


@pytest.mark.parametrize("inflation", ["axes", "minkowski"])
def test_obstacle_points_inside_ellipsoid_minus_r(inflation):
    """Points in the obstacle lie in the ellipsoid with r taken off again (r = 0 here)."""
    for _ in range(20):
        c = RNG.uniform(-3, 3, 3)
        h = RNG.uniform(0.05, 2.0, 3)
        yaw = RNG.uniform(-np.pi, np.pi)
        rho, height = RNG.uniform(0.05, 1.0), RNG.uniform(0.1, 4.0)
        pts = np.vstack(
            [_in_box(2000, c, h, yaw), c + yaw_matrix(yaw) @ (np.array([1, -1, 1]) * h)]
        )
        assert box_ellipsoid(c, h, yaw, 0.0, inflation).level(pts).max() <= 1 + 1e-9
        pts = _in_cylinder(2000, c, rho, height)
        assert cylinder_ellipsoid(c, rho, height, 0.0, inflation).contains(pts).all()
        pts = c + _unit(2000) * RNG.uniform(0, 1, (2000, 1)) ** (1 / 3) * rho
        assert sphere_ellipsoid(c, rho, 0.0).contains(pts).all()
        # the inflated ellipsoid holds each face centre pushed r outwards (the gap formula)
        r = RNG.uniform(0.05, 0.5)
        e = box_ellipsoid(c, h, yaw, r, inflation)
        R = yaw_matrix(yaw)
        for k in range(3):
            for sgn in (-1.0, 1.0):
                assert e.level(c + sgn * (h[k] + r) * R[:, k])[0] <= 1 + 1e-12


def test_minkowski_inflation_contains_every_point_within_r():
    for _ in range(20):
        c, h, r = RNG.uniform(-3, 3, 3), RNG.uniform(0.02, 3.0, 3), RNG.uniform(0.05, 0.6)
        yaw = RNG.uniform(-np.pi, np.pi)
        e = box_ellipsoid(c, h, yaw, r, "minkowski")
        pts = _in_box(4000, c, h, yaw) + r * _unit(4000)
        corners = c + (np.array([1, -1, 1]) * h) @ yaw_matrix(yaw).T + r * _unit(4000)
        assert e.contains(pts).all() and e.contains(corners).all()
        rho, height = RNG.uniform(0.05, 1.0), RNG.uniform(0.1, 4.0)
        e = cylinder_ellipsoid(c, rho, height, r, "minkowski")
        assert e.contains(_in_cylinder(4000, c, rho, height) + r * _unit(4000)).all()


def _support_deficit(h, r):
    """max over directions of (box + ball support) - (axes-inflated ellipsoid support)."""
    v = _unit(200_000)
    box = np.abs(v) @ h + r
    ell = np.sqrt((v**2) @ ((np.sqrt(3) * h + r) ** 2))
    return float(np.max(box - ell))


def test_axes_inflation_deficit_is_what_the_docstring_says():
    """Semi-axes + r is not a Minkowski outer bound; pin how far off it is here."""
    assert 0.0 < _support_deficit(np.array([0.5, 0.5, 2.0]), 0.2) < 0.02
    pillar = _support_deficit(np.array([0.5, 0.5, 4.0]), 0.2)  # NarrowGap's pillars
    assert 0.02 < pillar < 0.03
    assert _support_deficit(np.array([0.5, 0.5, 0.5]), 0.2) < 1e-3  # cube: exact


def test_cylinder_ellipsoid_is_the_smallest_of_its_kind():
    rho, h = 0.3, 2.0  # radius, half height
    e = cylinder_ellipsoid((0, 0, 0), rho, 2 * h)
    a, c = e.semi_axes[0], e.semi_axes[2]
    assert np.isclose(a, CYLINDER_LATERAL * rho) and np.isclose(c, np.sqrt(3) * h)
    assert np.isclose(rho**2 / a**2 + h**2 / c**2, 1.0)  # the rim touches
    # every enclosing spheroid touching the rim: a = rho/sqrt(s), c = h/sqrt(1-s)
    s = np.linspace(0.01, 0.99, 9801)
    vol = (rho**2 / s) * (h / np.sqrt(1 - s))
    assert a * a * c <= vol.min() * (1 + 1e-6)


def test_polytope_contains_ellipsoid_and_touches_it():
    for face_set in ("box", "box-corners", "box-edges", "all"):
        dirs = face_directions(face_set)
        assert np.allclose(np.linalg.norm(dirs, axis=1), 1.0)
        e = Ellipsoid(RNG.uniform(-2, 2, 3), yaw_matrix(0.7), np.array([0.4, 1.1, 2.5]))
        n, b = polytope_faces(e, dirs)
        surf = e.center + (_unit(5000) * e.semi_axes) @ e.rotation.T
        assert ((surf - e.center) @ n.T - b).max() <= 1e-9
        touch = e.center + e.rotation @ (e.semi_axes**2 * dirs[0]) / b[0]
        assert np.isclose(e.level(touch)[0], 1.0) and np.isclose(n[0] @ (touch - e.center), b[0])


def test_fit_box_recovers_a_yawed_box():
    c, h, yaw = np.array([2.0, -1.0, 1.5]), np.array([1.0, 0.3, 0.5]), 0.4
    pts = _in_box(3000, c, h, yaw)
    fc, fh, fyaw = fit_box(pts)
    assert np.allclose(fc, c, atol=0.05) and np.allclose(fh, h, atol=0.05)
    assert np.isclose(np.cos(2 * (fyaw - yaw)), 1.0, atol=1e-3)
    assert box_ellipsoid(fc, fh, fyaw).contains(pts).all()


def test_clusters_floor_and_nearest():
    a = RNG.normal(size=(50, 3)) * 0.05 + [3.0, 0.0, 0.0]
    b = RNG.normal(size=(40, 3)) * 0.05 + [0.0, 3.0, 0.0]
    groups = euclidean_clusters(np.vstack([a, b, [[10.0, 10.0, 10.0]]]), 0.3, min_points=3)
    assert [len(g) for g in groups] == [50, 40]
    floor = np.column_stack([RNG.uniform(-3, 3, (200, 2)), np.full(200, -1.5)])  # z = 0 world
    pts = np.vstack([a, floor])
    ells = lidar_ellipsoids(pts, np.ones(len(pts), bool), [0, 0, 1.5], 0.2, LidarClustering())
    assert len(ells) == 1 and np.allclose(ells[0].center, [3.0, 0.0, 1.5], atol=0.1)
    far = Ellipsoid([10, 0, 0], np.eye(3), np.ones(3))
    near = Ellipsoid([2, 0, 0], np.eye(3), np.ones(3))
    assert nearest([far, near], np.zeros(3), 1)[0] is near


def test_narrow_gap_default_is_closed_and_wide_gap_open_for_the_oracle_ellipsoids():
    """The planners' own inflated ellipsoids (oracle source, r = 0.2 m) cover the crossing
    plane x = 6 m inside the bounds shrunk by r at the default gap (every height the
    planner may fly), and leave a channel at the gap 20 % wider than 2 r + w (sqrt(3) - 1)."""
    from planners.ellipsoid.sources import oracle_ellipsoids
    from sh_gym.scenarios import make_scenario

    r = 0.2
    for gap, closed in ((0.9, True), (1.2 * (2 * r + np.sqrt(3) - 1), False)):
        spec = make_scenario("NarrowGap", np.random.default_rng(0), gap_width=gap, jitter=0.0)
        ells = oracle_ellipsoids(spec.obstacles, r)
        lo, hi = np.array(spec.bounds_min) + r, np.array(spec.bounds_max) - r
        y, z = np.meshgrid(np.linspace(lo[1], hi[1], 101), np.linspace(lo[2], hi[2], 151))
        plane = np.stack([np.full(y.size, 6.0), y.ravel(), z.ravel()], 1)
        level = np.min([e.level(plane) for e in ells], axis=0).reshape(z.shape)
        if closed:
            assert level.max() < 1.0
        else:  # open at every flight height, around y = 0
            assert np.all((level > 1.0).any(axis=1))


def test_a_face_seen_from_one_side_is_given_depth_behind_it():
    # The lidar sees the 1 m wide face x = 2 of a box (drone at the origin, z 1..2 m).
    y, z = np.meshgrid(np.linspace(-0.5, 0.5, 21), np.linspace(1.0, 2.0, 21))
    face = np.stack([np.full(y.size, 2.0), y.ravel(), z.ravel()], 1)
    hits = np.ones(len(face), bool)
    drone = np.zeros(3)
    thin = lidar_ellipsoids(face - drone, hits, drone, 0.2, LidarClustering(assumed_half_depth=0))
    deep = lidar_ellipsoids(face - drone, hits, drone, 0.2, LidarClustering())
    assert len(thin) == len(deep) == 1
    (t,), (d,) = thin, deep
    assert np.isclose(t.center[0], 2.0, atol=1e-6)
    assert np.isclose(d.center[0], 2.0 + 0.45, atol=1e-6)  # 0.5 m half depth, behind the face
    behind = np.array([[2.8, 0.0, 1.5]])  # inside the real box, 0.8 m behind the face
    assert d.contains(behind).all() and not t.contains(behind).any()
    with pytest.raises(ValueError, match="assumed_half_depth"):
        LidarClustering(assumed_half_depth=-1.0)
