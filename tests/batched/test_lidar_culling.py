"""The batched lidar's culling (body-frame ray bins, bounding cones, heading wedges of
vertical cylinders) drops no hit: the culled ranges equal a brute-force cast over every
ray and primitive, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy.spatial.transform import Rotation

from sh_gym import scenarios
from sh_gym.batched.quat import quat_to_matrix
from sh_gym.batched.raycast import ray_bins, ray_primitive, scan_worlds
from sh_gym.batched.scene import Scene, update_centres
from sh_gym.scenarios.motion import Motion, PathKind
from sh_gym.scenarios.raycast import PrimitiveRaycaster
from sh_gym.scenarios.types import Box, Capsule, Cylinder, ScenarioSpec, Sphere, at_time
from sh_gym.sim.lidar import Lidar, LidarConfig

DIRS = np.ascontiguousarray(Lidar(LidarConfig()).directions)
MAX_RANGE = 8.0


@njit(cache=True)
def _brute(pos, quat, dirs, max_range, n_obs, okind, oc, orot, osz, out):
    """Every ray against the floor and every primitive, no culling (the kernel's arithmetic)."""
    R = np.empty(9)
    for i in range(pos.shape[0]):
        o = pos[i]
        quat_to_matrix(quat[i], R)
        for j in range(dirs.shape[0]):
            bx, by, bz = dirs[j, 0], dirs[j, 1], dirs[j, 2]
            dx = R[0] * bx + R[1] * by + R[2] * bz
            dy = R[3] * bx + R[4] * by + R[5] * bz
            dz = R[6] * bx + R[7] * by + R[8] * bz
            t = o[2] / -dz if dz < 0.0 else np.inf
            for m in range(n_obs[i]):
                rot = orot[i, m]
                px, py, pz = -(oc[i, m, 0] - o[0]), -(oc[i, m, 1] - o[1]), -(oc[i, m, 2] - o[2])
                lx = rot[0] * px + rot[3] * py + rot[6] * pz
                ly = rot[1] * px + rot[4] * py + rot[7] * pz
                lz = rot[2] * px + rot[5] * py + rot[8] * pz
                ldx = rot[0] * dx + rot[3] * dy + rot[6] * dz
                ldy = rot[1] * dx + rot[4] * dy + rot[7] * dz
                ldz = rot[2] * dx + rot[5] * dy + rot[8] * dz
                t = min(t, ray_primitive(okind[i, m], rot, osz[i, m], lx, ly, lz, ldx, ldy, ldz))
            out[i, j] = 0.0 if o[2] <= 0.0 else (t if t <= max_range else np.inf)


def _cast_both(scene: Scene, pos, quat):
    n_obs, okind, _, oc, orot, osz, obr, *_ = scene.arrays()
    n = len(pos)
    culled, brute = np.empty((n, len(DIRS))), np.empty((n, len(DIRS)))
    scan_worlds(pos, quat, DIRS, ray_bins(DIRS), MAX_RANGE, np.ones(n, bool), n_obs, okind, oc,
                orot, osz, obr, culled)  # fmt: skip
    _brute(pos, quat, DIRS, MAX_RANGE, n_obs, okind, oc, orot, osz, brute)
    return culled, brute


def _random_scene(rng: np.random.Generator, n_trees: int) -> ScenarioSpec:
    """Yawed boxes, spheres, tilted capsules and vertical cylinders (trees) around the origin,
    some wider than the sensor's distance to them (the origin inside their bounding balls)."""
    obs = []
    for _ in range(n_trees):
        c = rng.uniform([-6, -6, 0], [6, 6, 0]) + [0, 0, 2.0]
        obs.append(Cylinder(tuple(c), float(rng.uniform(0.05, 0.5)), 4.0))
    for _ in range(rng.integers(1, 4)):
        obs.append(
            Box(
                tuple(rng.uniform([-5, -5, 0.2], [5, 5, 3])),
                tuple(rng.uniform(0.05, 3.0, 3)),
                yaw=float(rng.uniform(-3, 3)),
            )
        )
        obs.append(Sphere(tuple(rng.uniform([-5, -5, 0.2], [5, 5, 3])), float(rng.uniform(0.1, 2))))
        obs.append(
            Capsule(
                tuple(rng.uniform([-5, -5, 0.5], [5, 5, 3])),
                float(rng.uniform(0.1, 0.6)),
                float(rng.uniform(0.2, 2.0)),
                yaw=float(rng.uniform(-3, 3)),
                tilt=float(rng.uniform(0, 3)),
            )
        )
    return ScenarioSpec("random", (0, 0, 1), (9, 0, 1), tuple(obs))


@pytest.mark.parametrize("n_trees", [0, 2, 12])  # below and above the heading-wedge threshold
def test_culled_equals_brute_force_on_random_scenes(n_trees):
    rng = np.random.default_rng(n_trees)
    n = 12
    scene = Scene(n)
    for i in range(n):  # each world its own scene
        scene.set_world(i, _random_scene(rng, n_trees))
    pos = rng.uniform([-3, -3, 0.3], [3, 3, 2.5], (n, 3))
    quat = Rotation.random(n, random_state=n_trees).as_quat()
    quat[:3] = [0.0, 0.0, 0.0, 1.0]  # level drones too (vertical rays, exact axes)
    culled, brute = _cast_both(scene, pos, quat)
    np.testing.assert_array_equal(culled, brute)
    assert np.isfinite(culled).mean() > 0.3


def _grazing_scene(o: np.ndarray, world_dirs: np.ndarray, rng) -> tuple[ScenarioSpec, list]:
    """Spheres and vertical cylinders placed so that chosen rays touch them tangentially."""
    obs, picked = [], []
    for j in rng.choice(len(world_dirs), 10, replace=False):
        d = world_dirs[j]
        t, r = float(rng.uniform(1.0, 6.0)), float(rng.uniform(0.1, 1.0))
        if len(obs) % 2 == 0:  # sphere tangent to ray j at distance t
            nrm = np.cross(d, rng.normal(size=3))
            c = o + t * d + r * nrm / np.linalg.norm(nrm)
            obs.append(Sphere(tuple(c), r))
        else:  # vertical cylinder whose axis circle ray j's heading touches
            h = d[:2] / np.linalg.norm(d[:2])
            cxy = o[:2] + t * h + r * np.array([-h[1], h[0]])
            obs.append(Cylinder((float(cxy[0]), float(cxy[1]), 2.0), r, 4.0))
        picked.append(j)
    for k in range(4):  # enough tall cylinders for the heading-wedge path
        obs.append(Cylinder((7.0 * math.cos(k), 7.0 * math.sin(k), 2.0), 0.2, 4.0))
    return ScenarioSpec("grazing", (0, 0, 1), (9, 0, 1), tuple(obs)), picked


def test_grazing_rays_are_not_culled():
    rng = np.random.default_rng(7)
    n = 6
    pos = np.tile([0.3, -0.2, 1.5], (n, 1))
    quat = Rotation.random(n, random_state=3).as_quat()
    scene = Scene(n)
    for i in range(n):
        wd = DIRS @ Rotation.from_quat(quat[i]).as_matrix().T
        spec, _ = _grazing_scene(pos[i], wd, rng)
        scene.set_world(i, spec)
    culled, brute = _cast_both(scene, pos, quat)
    np.testing.assert_array_equal(culled, brute)


def test_moving_obstacles_culled_at_their_current_pose():
    """Obstacles moved by their motion (the Dynamic scenario plus moving trees): the culling
    is rebuilt from the current centres, and agrees with the numpy caster at that time."""
    n, t = 8, 3.7
    specs = [scenarios.make_scenario("Dynamic", np.random.default_rng(i)) for i in range(n)]
    trees = tuple(Cylinder((2.0 + k, (-1) ** k * 1.5, 2.0), 0.3, 4.0,
                           motion=Motion((0.0, 0.8, 0.0), PathKind.BOUNCE, 2.0))
                  for k in range(5))  # fmt: skip
    specs = [ScenarioSpec(s.name, s.start_position, s.goal_position, s.obstacles + trees)
             for s in specs]  # fmt: skip
    scene = Scene(n)
    for i, s in enumerate(specs):
        scene.set_world(i, s)
    n_obs, okind, oc0, oc, orot, osz, obr, omk, omv, omext = scene.arrays()
    for i in range(n):
        update_centres(n_obs[i], oc0[i], omk[i], omv[i], omext[i], t, oc[i])
    rng = np.random.default_rng(5)
    pos = np.array([s.start_position for s in specs]) + rng.uniform(
        [1, -1, -0.5], [6, 1, 0.5], (n, 3)
    )
    quat = Rotation.random(n, random_state=4).as_quat()
    culled, brute = _cast_both(scene, pos, quat)
    np.testing.assert_array_equal(culled, brute)
    for i in range(n):
        moved = [at_time(o, t) for o in specs[i].obstacles]
        rot = Rotation.from_quat(quat[i]).as_matrix()
        ref = PrimitiveRaycaster(moved).cast(pos[i], DIRS @ rot.T, MAX_RANGE)
        np.testing.assert_array_equal(np.isfinite(ref), np.isfinite(culled[i]))
        fin = np.isfinite(ref)
        np.testing.assert_allclose(culled[i][fin], ref[fin], rtol=0, atol=1e-6)
