"""The lidar: ray patterns, a hand-computed scene, noise/dropout reproducibility, backends."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient

from sh_gym.contract import LidarSpec
from sh_gym.scenarios.types import Box
from sh_gym.sim.bodies import create_floor, create_obstacle_bodies
from sh_gym.sim.lidar import Backend, Lidar, LidarConfig, Pattern, ray_directions

# A box whose front face is the plane x = 2.5 (|y| <= 1, 1 <= z <= 3), sensor at (0, 0, 2).
BOX = Box((3.0, 0.0, 2.0), (0.5, 1.0, 1.0))
ORIGIN = np.array([0.0, 0.0, 2.0])


def yaw_matrix(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def expected_ranges(world_dirs, max_range):
    """By hand: the ray enters the box through its front face (the origin lies within
    the box's y and z slabs), else meets the floor 2 m below, else nothing."""
    dx, dy, dz = world_dirs.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t_face = 2.5 / dx
        front = (dx > 0) & (np.abs(t_face * dy) <= 1.0) & (np.abs(2.0 + t_face * dz - 2.0) <= 1.0)
        t_floor = 2.0 / -dz
    out = np.full(len(world_dirs), np.inf)
    floor = (dz < 0) & (t_floor <= max_range)
    out[floor] = t_floor[floor]
    out[front] = t_face[front]
    return out


@pytest.mark.parametrize("pattern", list(Pattern))
def test_directions_are_fixed_unit_vectors(pattern):
    cfg = LidarConfig(pattern=pattern, n_rays=1500, n_horizontal=72, n_vertical=12)
    d = ray_directions(cfg)
    assert d.shape == (cfg.num_rays, 3) and d.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_array_equal(d, ray_directions(cfg))
    lidar = Lidar(cfg)
    assert not lidar.directions.flags.writeable
    spec = lidar.spec()
    assert isinstance(spec, LidarSpec) and spec.max_range == cfg.max_range
    np.testing.assert_array_equal(spec.directions, d)


def test_fibonacci_covers_the_sphere_evenly():
    d = ray_directions(LidarConfig(n_rays=2048))
    assert np.abs(d.mean(axis=0)).max() < 5e-3
    octant = (d[:, 0] > 0) * 4 + (d[:, 1] > 0) * 2 + (d[:, 2] > 0)
    counts = np.bincount(octant, minlength=8)
    assert counts.min() > 0.9 * 2048 / 8 and counts.max() < 1.1 * 2048 / 8
    # every direction on the sphere has a ray within ~ sqrt(4 pi / n) radians
    probe = np.random.default_rng(0).normal(size=(500, 3))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    worst = np.arccos(np.clip((probe @ d.T).max(axis=1), -1, 1)).max()
    assert worst < 1.2 * math.sqrt(4 * math.pi / 2048)


def test_spinning_pattern_is_a_range_image():
    cfg = LidarConfig(pattern=Pattern.SPINNING, n_horizontal=8, n_vertical=3, fov_vertical=1.0)
    d = ray_directions(cfg).reshape(3, 8, 3)
    elev = np.arcsin(d[..., 2])
    np.testing.assert_allclose(elev[:, 0], [-0.5, 0.0, 0.5], atol=1e-12)  # rows = rings
    np.testing.assert_allclose(elev, elev[:, :1] * np.ones((1, 8)), atol=1e-12)
    az = np.arctan2(d[1, :, 1], d[1, :, 0])
    np.testing.assert_allclose(np.diff(az), 2 * math.pi / 8, atol=1e-12)
    assert cfg.num_rays == 24


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_hand_computed_box_scene(yaw):
    lidar = Lidar(LidarConfig(n_rays=2000, max_range=8.0))
    rot = yaw_matrix(yaw)
    ranges, hits = lidar.scan(ORIGIN, rot, [BOX], np.random.default_rng(0), return_hits=True)
    assert ranges.dtype == np.float32 and ranges.shape == (2000,)
    want = expected_ranges(lidar.directions @ rot.T, 8.0)
    np.testing.assert_array_equal(hits, np.isfinite(want))
    np.testing.assert_allclose(ranges[hits], want[hits], rtol=1e-6)
    assert np.all(ranges[~hits] == np.float32(8.0))
    # the rays that hit the box are those pointing at it in the world, whatever the yaw
    world = lidar.directions @ rot.T
    x, y, z = world.T
    face = (x > 0) & (np.abs(y) < 0.35 * x) & (np.abs(z) < 0.35 * x)  # surely at the face
    assert face.sum() > 50 and np.all(hits[face])
    np.testing.assert_allclose(ranges[face] * world[face, 0], 2.5, rtol=1e-6)


def test_min_range_clips_close_hits_and_no_hit_is_exactly_max_range():
    cfg = LidarConfig(n_rays=512, max_range=3.0, min_range=0.3)
    lidar = Lidar(cfg)
    near = Box((0.2, 0.0, 2.0), (0.05, 0.3, 0.3))  # 0.15 m in front
    ranges, hits = lidar.scan(ORIGIN, np.eye(3), [near], np.random.default_rng(0), return_hits=True)
    front = lidar.directions[:, 0] > 0.95
    assert np.all(hits[front]) and np.all(ranges[front] == np.float32(0.3))
    up = lidar.directions[:, 2] > 0.95
    assert np.all(~hits[up]) and np.all(ranges[up] == np.float32(3.0))


def test_noise_and_dropout_are_reproducible_and_seeded():
    cfg = LidarConfig(n_rays=1024, noise_std=0.02, dropout=0.1)
    lidar = Lidar(cfg)

    def scan(seed):
        return lidar.scan(ORIGIN, np.eye(3), [BOX], np.random.default_rng(seed), return_hits=True)

    r1, h1 = scan(1)
    r1b, h1b = scan(1)
    r2, h2 = scan(2)
    np.testing.assert_array_equal(r1, r1b)
    np.testing.assert_array_equal(h1, h1b)
    assert not np.array_equal(r1, r2) and not np.array_equal(h1, h2)
    clean, clean_hits = Lidar(LidarConfig(n_rays=1024)).scan(
        ORIGIN, np.eye(3), [BOX], np.random.default_rng(0), return_hits=True
    )
    dropped = clean_hits & ~h1
    assert 0.05 < dropped.sum() / clean_hits.sum() < 0.15
    assert np.all(r1[~h1] == np.float32(cfg.max_range))
    err = (r1 - clean)[h1].astype(float)
    assert abs(err.mean()) < 0.005 and 0.015 < err.std() < 0.025
    assert np.all((r1 >= cfg.min_range) & (r1 <= cfg.max_range))


def test_noiseless_scan_uses_no_randomness():
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    Lidar().scan(ORIGIN, np.eye(3), [BOX], rng)
    assert rng.bit_generator.state == before


def test_moving_obstacles_update_the_cached_caster():
    lidar = Lidar(LidarConfig(n_rays=256))
    fwd = np.argmax(lidar.directions[:, 0])
    a = lidar.scan(ORIGIN, np.eye(3), (BOX,), np.random.default_rng(0))
    moved = Box((4.0, 0.0, 2.0), (0.5, 1.0, 1.0))
    b = lidar.scan(ORIGIN, np.eye(3), [moved], np.random.default_rng(0))
    assert b[fwd] - a[fwd] == pytest.approx(1.0 / lidar.directions[fwd, 0], rel=1e-5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_rays": 0},
        {"n_rays": 10.5},
        {"max_range": -1.0},
        {"min_range": 9.0},
        {"noise_std": -0.1},
        {"dropout": 1.0},
        {"fov_vertical": 4.0},
        {"max_range": float("nan")},
        {"pattern": "cube"},
        {"backend": "optix"},
    ],
)
def test_config_validation(kwargs):
    with pytest.raises(ValueError):
        LidarConfig(**kwargs)


def test_pybullet_backend_matches_on_the_hand_scene_and_ignores_the_drone():
    client = BulletClient(p.DIRECT)
    try:
        create_floor(client)
        create_obstacle_bodies(client, [BOX])
        drone = client.createMultiBody(
            0.5,
            client.createCollisionShape(p.GEOM_BOX, halfExtents=[0.15, 0.15, 0.04]),
            basePosition=ORIGIN.tolist(),
        )
        fast = Lidar(LidarConfig(n_rays=1024))
        slow = Lidar(LidarConfig(n_rays=1024, backend=Backend.PYBULLET))
        rng = np.random.default_rng(0)
        r_f, h_f = fast.scan(ORIGIN, np.eye(3), [BOX], rng, return_hits=True)
        r_s, h_s = slow.scan(
            ORIGIN, np.eye(3), [BOX], rng, client=client, exclude_body=drone, return_hits=True
        )
        assert np.mean(h_f == h_s) > 0.995
        both = h_f & h_s
        np.testing.assert_allclose(r_s[both], r_f[both], atol=1e-3)
        with pytest.raises(ValueError, match="client"):
            slow.scan(ORIGIN, np.eye(3), [BOX], rng)
    finally:
        client.disconnect()
