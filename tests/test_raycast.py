"""The exact numpy ray caster: closed-form cases, exactness, and agreement with rayTestBatch.

Tolerance against PyBullet, and why: Bullet casts rays against convex shapes with
btSubsimplexConvexCast by default (its header calls it "approximate but faster"); the
iteration stops once the ray point is within about 1 mm of the shape. We measured its
hit points lying 0 to 1.0 mm *outside* the exact surfaces (inside by more than 2e-5 m
for about 1 ray in 10,000, by at most 0.2 mm, near box edges), so:
- a ray both call a hit agrees along the ray to 1 mm unless it meets the surface at a
  grazing angle (1 mm from the surface is 1 mm / cos(incidence) along the ray); we check
  Bullet's hit point is within 1 mm of our exact surface and that >= 93 % of the rays
  agree to 1 mm outright (measured 94.8-98.9 % over 8 random scenes; the rest are
  grazing or near-edge hits);
- hit/no-hit may differ only for rays passing within 1 mm of a silhouette (checked by
  the ray's exact closest approach, a convex 1-D minimisation per obstacle).
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from pybullet_utils.bullet_client import BulletClient
from scipy.optimize import minimize_scalar

from sh_gym.scenarios.geometry import min_signed_distance, signed_distance
from sh_gym.scenarios.types import Box, Cylinder, Sphere
from sh_gym.sim.bodies import create_floor, create_obstacle_bodies
from sh_gym.sim.lidar import MAX_RAYS_PER_BATCH, pybullet_cast
from sh_gym.sim.raycast import PrimitiveRaycaster, cast_rays

BULLET_TOL = 1.0e-3  # m, Bullet's ray-vs-convex convergence tolerance (see module docstring)
BULLET_EPS = 2e-5  # m, Bullet's rounding on the inner side


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_dirs(rng, n):
    return unit(rng.normal(size=(n, 3)))


def random_scene(rng, n=12):
    obs = []
    for _ in range(n):
        c = (rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(0.3, 3.0))
        k = rng.integers(3)
        if k == 0:
            obs.append(Box(c, tuple(rng.uniform(0.1, 1.0, 3)), yaw=rng.uniform(-np.pi, np.pi)))
        elif k == 1:
            obs.append(Cylinder(c, rng.uniform(0.1, 0.8), rng.uniform(0.2, 3.0)))
        else:
            obs.append(Sphere(c, rng.uniform(0.1, 1.0)))
    return obs


def free_origin(rng, obs):
    while True:
        o = np.array([0.0, 0.0, 1.5]) + rng.uniform(-1.0, 1.0, 3)
        if min_signed_distance(obs, o)[0] > 0.05:
            return o


# ---------------------------------------------------------------- closed-form cases


def test_sphere_box_cylinder_floor_known_distances():
    o = np.zeros(3) + [0, 0, 2.0]
    obs = [
        Sphere((5, 0, 2), 1.0),
        Box((0, 4, 2), (0.5, 0.5, 0.5), yaw=np.pi / 4),  # corner towards the origin
        Cylinder((-3, 0, 2), 0.5, 1.0),
    ]
    dirs = unit([[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, -1], [0, 0, 1], [0, -1, 0]])
    t = cast_rays(obs, o, dirs, max_range=10.0)
    np.testing.assert_allclose(t[:5], [4.0, 4 - 0.5 * np.sqrt(2), 2.5, 2.0, np.inf], atol=1e-12)
    assert t[5] == np.inf
    # cylinder caps: from straight above
    t = cast_rays([Cylinder((0, 0, 1), 0.5, 1.0)], (0.2, 0, 4), unit([[0, 0, -1]]), floor=False)
    np.testing.assert_allclose(t, [2.5], atol=1e-12)
    # a ray above the cap misses
    t = cast_rays([Cylinder((0, 0, 1), 0.5, 1.0)], (-2, 0, 1.6), unit([[1, 0, 0]]), floor=False)
    assert t[0] == np.inf


def test_origin_inside_and_range_limit():
    obs = [Sphere((0, 0, 2), 1.0), Box((5, 0, 2), (1, 1, 1))]
    d = random_dirs(np.random.default_rng(0), 100)
    assert np.all(cast_rays(obs, (0, 0, 2), d, 10.0) == 0.0)  # inside the sphere
    assert np.all(cast_rays(obs, (5, 0.5, 2.5), d, 10.0) == 0.0)  # inside the box
    assert np.all(cast_rays([], (0, 0, -0.1), d, 10.0) == 0.0)  # below the floor
    t = cast_rays(obs, (0, 0, 3.5), unit([[1, 0, -0.3]]), max_range=3.0)  # box beyond range
    assert t[0] == np.inf
    t = cast_rays(obs, (-20, 0, 2), unit([[1, 0, 0]]), max_range=np.inf, floor=False)
    np.testing.assert_allclose(t, [19.0], atol=1e-12)


def test_axis_parallel_rays_in_face_planes_do_not_produce_nan():
    box = Box((3, 0, 1), (0.5, 0.5, 0.5))
    dirs = unit([[1, 0, 0], [0, 0, 1], [0, 1, 0], [0, 0, -1]])
    for o in ([0, 0.5, 1.0], [0, 0, 1.5], [3, -2, 1.0], [3.5, 0.0, 3.0]):
        t = cast_rays([box, Cylinder((3, 0, 1), 0.5, 1.0)], o, dirs, 10.0, floor=False)
        assert not np.any(np.isnan(t))


@pytest.mark.parametrize("seed", range(4))
def test_hits_lie_on_the_surface_and_nothing_is_crossed_before(seed):
    rng = np.random.default_rng(seed)
    obs = random_scene(rng)
    o = free_origin(rng, obs)
    d = random_dirs(rng, 500)
    t = PrimitiveRaycaster(obs).cast(o, d, 10.0)
    hit = np.isfinite(t)
    pts = o + t[hit, None] * d[hit]
    surface = np.minimum(min_signed_distance(obs, pts), pts[:, 2])
    np.testing.assert_allclose(surface, 0.0, atol=1e-9)
    # points strictly before each hit (and along misses) are free
    frac = np.linspace(0.0, 0.999, 60)
    reach = np.where(hit, t, 10.0)
    samples = o + (frac[None, :, None] * reach[:, None, None]) * d[:, None, :]
    s = samples.reshape(-1, 3)
    assert np.all(np.minimum(min_signed_distance(obs, s), s[:, 2]) > -1e-9)


def test_culling_does_not_change_results():
    """Brute force over every ray/obstacle pair agrees with the culled cast."""
    rng = np.random.default_rng(7)
    obs = random_scene(rng, 40)
    o = free_origin(rng, obs)
    d = random_dirs(rng, 2000)
    fast = PrimitiveRaycaster(obs).cast(o, d, 6.0)
    brute = np.full(len(d), np.inf)
    for ob in obs:  # one obstacle at a time, no range limit: no culling can apply
        np.minimum(brute, PrimitiveRaycaster([ob], floor=False).cast(o, d), out=brute)
    np.minimum(brute, PrimitiveRaycaster([], floor=True).cast(o, d), out=brute)
    brute[brute > 6.0] = np.inf
    np.testing.assert_array_equal(fast, brute)


# ---------------------------------------------------------------- against rayTestBatch


def closest_approach(ob, o, d, t_max):
    """Min over t in [0, t_max] of signed_distance(ob, o + t d): exact (sd of a convex set
    is convex along a line)."""
    res = minimize_scalar(
        lambda t: signed_distance(ob, o + t * d)[0],
        bounds=(0.0, t_max),
        method="bounded",
        options={"xatol": 1e-9},
    )
    return min(res.fun, signed_distance(ob, o)[0], signed_distance(ob, o + t_max * d)[0])


@pytest.fixture
def client():
    c = BulletClient(p.DIRECT)
    yield c
    c.disconnect()


@pytest.mark.parametrize("seed", range(5))
def test_caster_agrees_with_ray_test_batch(client, seed):
    rng = np.random.default_rng(100 + seed)
    obs = random_scene(rng)
    create_floor(client)
    create_obstacle_bodies(client, obs)
    o = free_origin(rng, obs)
    d = random_dirs(rng, 2000)
    R = 10.0
    mine = PrimitiveRaycaster(obs).cast(o, d, R)
    bullet = pybullet_cast(client, o, d, R)
    both = np.isfinite(mine) & np.isfinite(bullet)
    assert both.sum() > 1000

    # Bullet's hit points lie within its tolerance outside our exact surfaces, never inside
    pts = o + bullet[both, None] * d[both]
    sd = np.minimum(min_signed_distance(obs, pts), pts[:, 2])
    assert np.abs(sd).max() < BULLET_TOL + 1e-6
    assert np.mean(sd < -BULLET_EPS) < 0.01  # it stops short; rarely, near box edges, inside
    err = np.abs(mine[both] - bullet[both])
    assert np.mean(err <= 1e-3) >= 0.93, f"only {np.mean(err <= 1e-3):.3f} within 1 mm"
    assert np.median(err) < 1e-4

    # disagreements on hit/no-hit only at silhouettes (ray passes within tolerance)
    for i in np.flatnonzero(np.isfinite(mine) != np.isfinite(bullet)):
        reach = min(mine[i], bullet[i]) + 1e-3
        gap = min(closest_approach(ob, o, d[i], reach) for ob in obs)
        assert abs(gap) <= BULLET_TOL + 1e-6, f"ray {i}: disagrees {gap * 1e3:.3f} mm off a surface"


def test_pybullet_cast_chunks_and_excludes_own_body(client):
    create_floor(client)
    create_obstacle_bodies(client, [Box((5, 0, 2), (0.5, 3, 2))])
    own = client.createMultiBody(
        1.0, client.createCollisionShape(p.GEOM_SPHERE, radius=0.3), basePosition=[1.0, 0, 2]
    )
    o = np.array([0.0, 0.0, 2.0])
    d = np.tile(unit([[1, 0, 0]]), (MAX_RAYS_PER_BATCH + 5, 1))  # > one batch
    seen = pybullet_cast(client, o, d, 8.0)
    np.testing.assert_allclose(seen, 0.7, atol=1e-3)  # the sphere in front
    past = pybullet_cast(client, o, d, 8.0, exclude_body=own)
    np.testing.assert_allclose(past, 4.5, atol=1e-9)  # the wall behind it


def test_bodies_match_the_primitives_and_move(client):
    from sh_gym.scenarios.geometry import aabb
    from sh_gym.scenarios.types import Motion, PathKind, at_time
    from sh_gym.sim.bodies import move_obstacle_bodies

    mover = Sphere((4, 0, 1.5), 0.5, motion=Motion((0, 1.0, 0), PathKind.BOUNCE, 2.0))
    obs = [Box((2, 3, 1), (0.5, 0.2, 1.0), yaw=0.5), Cylinder((-2, 1, 1), 0.3, 2.0), mover]
    ids = create_obstacle_bodies(client, obs)
    floor = create_floor(client)
    assert len(set(ids + [floor])) == 4
    for bid, ob in zip(ids, obs, strict=True):
        lo, hi = client.getAABB(bid)
        want_lo, want_hi = aabb(ob)
        np.testing.assert_allclose(lo, want_lo, atol=0.05)  # Bullet pads AABBs by its margin
        np.testing.assert_allclose(hi, want_hi, atol=0.05)
    later = [at_time(o, 1.0) for o in obs]
    move_obstacle_bodies(client, ids, later)
    pos, _ = client.getBasePositionAndOrientation(ids[2])
    np.testing.assert_allclose(pos, (4, 1, 1.5), atol=1e-9)
    o, d = np.array([4.0, 1.0, 4.0]), unit([[0, 0, -1]])
    np.testing.assert_allclose(pybullet_cast(client, o, d, 8.0), [2.0], atol=BULLET_TOL)
    with pytest.raises(ValueError):
        move_obstacle_bodies(client, ids[:2], later)
