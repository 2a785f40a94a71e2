"""Exact distance and contact between the drone's collision shape and the primitives."""

from __future__ import annotations

import numpy as np
import pytest

from sh_gym.batched import collision as C
from sh_gym.batched import params as P
from sh_gym.batched.quat import quat_to_matrix
from sh_gym.batched.scene import Scene, UnsupportedPrimitiveError
from sh_gym.scenarios.geometry import signed_distance
from sh_gym.scenarios.primitives import ShapeKind
from sh_gym.scenarios.types import Box, Capsule, Cylinder, ScenarioSpec
from sh_gym.sim.controller import ControllerGains
from sh_gym.sim.quadrotor import QuadrotorParams

AIRFRAME = QuadrotorParams()
PRM, ROTORS, _ = P.pack(AIRFRAME, ControllerGains(), 240.0)


def _rot(yaw: float) -> np.ndarray:
    R = np.empty(9)
    quat_to_matrix(np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]), R)
    return R


def test_distance_to_a_sphere_equals_the_analytic_one():
    # yawed drone: its parts are a yawed box and vertical disks, whose exact signed
    # distance fields (sh_gym.scenarios.geometry) give the reference
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(200):
        yaw = rng.uniform(-3, 3)
        R = _rot(yaw)
        pos = np.array([0.0, 0.0, 1.5])
        c = pos + rng.normal(size=3) * 0.3
        r = rng.uniform(0.05, 0.3)
        d = C.drone_obstacle_distance(pos, R, PRM, ROTORS, C.SPHERE, c, np.eye(3).ravel(),
                                      np.array([r, 0.0, 0.0]))  # fmt: skip
        h = AIRFRAME.rotor_disk_height()
        rm = R.reshape(3, 3)
        parts = [Box(tuple(pos), AIRFRAME.body_half_extents, yaw=yaw)] + [
            Cylinder(tuple(pos + rm @ np.array([x, y, h])), AIRFRAME.prop_radius, 0.01)
            for x, y in AIRFRAME.rotor_positions
        ]
        ref = min(float(signed_distance(p, c)[0]) for p in parts) - r
        if ref > 0:
            worst = max(worst, abs(d - ref))
        else:
            assert d <= 1e-9
    assert worst < 1e-8


def test_contact_against_pybullet_on_static_boxes():
    """PyBullet reports a box contact exactly when a part penetrates (measured in sh_gym.sim)."""
    from sh_gym.sim.world import World

    world = World(AIRFRAME, 240.0, visual=False)
    try:
        box = Box((0.0, 0.0, 1.5), (0.5, 0.5, 1.5))
        scene = Scene(1)
        scene.set_world(0, ScenarioSpec("b", (0, 0, 1), (5, 0, 1), (box,)))
        n_obs, okind, _, oc, orot, osz, obr, *_ = scene.arrays()
        for gap in (0.01, 0.001, -0.001, -0.01):
            x = -(0.5 + AIRFRAME.rotor_positions[2][0] + AIRFRAME.prop_radius + gap)
            world.reset([box], (x, 0.0, 1.5), 0.0)
            world.client.setGravity(0, 0, 0)
            world.step()  # contacts are computed at the pose before the step
            pos = np.array([x, 0.0, 1.5])
            ours = C.drone_contact(pos, _rot(0.0), PRM, ROTORS, n_obs[0], okind[0], oc[0],
                                   orot[0], osz[0], obr[0])  # fmt: skip
            assert ours == world.in_contact() == (gap < 0)
            d = C.drone_clearance(pos, _rot(0.0), PRM, ROTORS, n_obs[0], okind[0], oc[0],
                                  orot[0], osz[0], obr[0])  # fmt: skip
            assert d == pytest.approx(max(gap, 0.0), abs=1e-9)
    finally:
        world.close()


def test_floor_contact():
    pos = np.array([0.0, 0.0, AIRFRAME.body_half_extents[2] - 1e-4])
    assert C.floor_penetrates(pos, _rot(0.0), PRM, ROTORS)
    pos[2] = AIRFRAME.body_half_extents[2] + 1e-4 + 0.03
    assert not C.floor_penetrates(pos, _rot(0.0), PRM, ROTORS)


def test_every_registered_primitive_has_a_batched_kernel():
    from sh_gym.batched.scene import BATCHED_KERNELS
    from sh_gym.scenarios.primitives import PRIMITIVES

    assert set(PRIMITIVES) <= set(BATCHED_KERNELS)


def test_a_primitive_without_a_batched_kernel_is_a_clear_error(monkeypatch):
    from sh_gym.batched import scene as S

    monkeypatch.delitem(S.BATCHED_KERNELS, ShapeKind.CAPSULE)
    spec = ScenarioSpec("t", (0, 0, 1), (5, 0, 1), (Capsule((3.0, 0.0, 1.0), 0.2, 0.5),))
    with pytest.raises(UnsupportedPrimitiveError, match="'capsule' has no batched kernel"):
        Scene(1).set_world(0, spec)
    assert issubclass(UnsupportedPrimitiveError, ValueError)


def test_capsule_distance_and_rays_are_exact():
    """A tilted capsule: GJK distance vs its own signed distance, rays vs the numpy caster."""
    from scipy.spatial.transform import Rotation

    from sh_gym.batched.raycast import ray_bins, scan_worlds
    from sh_gym.scenarios.raycast import PrimitiveRaycaster
    from sh_gym.sim.lidar import Lidar, LidarConfig

    cap = Capsule((2.0, 0.3, 1.4), 0.25, 0.6, yaw=0.7, tilt=1.1)
    scene = Scene(1)
    scene.set_world(0, ScenarioSpec("c", (0, 0, 1), (5, 0, 1), (cap,)))
    n_obs, okind, _, oc, orot, osz, obr, *_ = scene.arrays()
    rng = np.random.default_rng(3)
    for _ in range(50):
        p = np.array(cap.center) + rng.normal(size=3) * 0.8
        # a point-sized probe: GJK from a tiny sphere equals the signed distance
        d = C.core_distance(C.SPHERE, p, np.eye(3).ravel(), np.zeros(3), okind[0, 0], oc[0, 0],
                            orot[0, 0], osz[0, 0]) - osz[0, 0, 0]  # fmt: skip
        ref = float(cap.signed_distance(p[None])[0])
        if ref > 0:
            assert d == pytest.approx(ref, abs=1e-8)
    dirs = np.ascontiguousarray(Lidar(LidarConfig()).directions)
    pos = np.array([[0.2, -0.4, 1.3]])
    quat = Rotation.from_euler("xyz", [0.2, -0.1, 0.5]).as_quat()[None]
    out = np.empty((1, len(dirs)))
    scan_worlds(pos, quat, dirs, ray_bins(dirs), 8.0, np.ones(1, bool), n_obs, okind, oc, orot,
                osz, obr, out)  # fmt: skip
    rot = Rotation.from_quat(quat[0]).as_matrix()
    ref = PrimitiveRaycaster([cap]).cast(pos[0], dirs @ rot.T, 8.0)
    np.testing.assert_array_equal(np.isfinite(ref), np.isfinite(out[0]))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(out[0][fin], ref[fin], rtol=0, atol=1e-6)


def test_contact_margin_counts_a_near_miss_as_a_contact():
    """A rotor 10 mm from a box face: no contact by default, a contact with a 20 mm margin."""
    box = Box((0.0, 0.0, 1.5), (0.5, 0.5, 1.5))
    scene = Scene(1)
    scene.set_world(0, ScenarioSpec("b", (0, 0, 1), (5, 0, 1), (box,)))
    n_obs, okind, _, oc, orot, osz, obr, *_ = scene.arrays()
    x = -(0.5 + AIRFRAME.rotor_positions[2][0] + AIRFRAME.prop_radius + 0.01)
    pos = np.array([x, 0.0, 1.5])
    for margin, expected in ((0.0, False), (0.005, False), (0.02, True)):
        prm, rotors, _ = P.pack(AIRFRAME, ControllerGains(), 240.0, contact_margin=margin)
        hit = C.drone_contact(pos, _rot(0.0), prm, rotors, n_obs[0], okind[0], oc[0], orot[0],
                              osz[0], obr[0])  # fmt: skip
        assert hit == expected, margin
    assert PRM[P.CONTACT_MARGIN] == 0.0  # the default is PyBullet's rule
    with pytest.raises(ValueError, match="contact_margin"):
        P.pack(AIRFRAME, ControllerGains(), 240.0, contact_margin=-0.01)
