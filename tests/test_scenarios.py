"""Built-in scenarios: determinism, guarantees (free start/goal, obstacles in bounds),
NarrowGap geometry, parameters, and the exact signed distances they rely on."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sh_gym.scenarios import (
    CLEARANCE,
    SCENARIOS,
    Box,
    Cylinder,
    Motion,
    PathKind,
    ScenarioError,
    ScenarioSpec,
    Sphere,
    at_time,
    default_params,
    ellipsoid_required_width,
    make_scenario,
    scenario_names,
)
from sh_gym.scenarios.geometry import aabb, signed_distance, swept_signed_distance

NAMES = [
    "NarrowGap",
    "Corridor",
    "Window",
    "Forest",
    "Clutter",
    "BugTrap",
    "Dynamic",
    "Maze",
    "Rooms",
    "Crowd",
]
SEEDS = range(6)


def make(name, seed, **kw) -> ScenarioSpec:
    return make_scenario(name, np.random.default_rng(seed), **kw)


def test_registry_names():
    assert scenario_names() == NAMES
    assert set(SCENARIOS) == set(NAMES)
    for name in NAMES:
        params = default_params(name)
        assert dataclasses.is_dataclass(params)
        with pytest.raises(dataclasses.FrozenInstanceError):
            params.time_limit = 1.0


@pytest.mark.parametrize("name", NAMES)
def test_deterministic_given_the_seed(name):
    specs = [make(name, s) for s in SEEDS]
    for s, spec in zip(SEEDS, specs, strict=True):
        assert make(name, s) == spec
    assert len({repr(sp) for sp in specs}) == len(specs)  # every seed gives another scene


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("seed", SEEDS)
def test_start_goal_free_and_obstacles_in_bounds(name, seed):
    spec = make(name, seed)
    pts = np.array([spec.start_position, spec.goal_position])
    lo, hi = np.array(spec.bounds_min), np.array(spec.bounds_max)
    assert np.all(pts > lo) and np.all(pts < hi)
    assert lo[2] == 0.0
    assert 8.0 <= np.linalg.norm(pts[1] - pts[0]) <= 15.0
    for ob in spec.obstacles:
        assert signed_distance(ob, pts).min() >= CLEARANCE - 1e-9
        # moving obstacles: along their path too (bounce: whole segment; linear: 60 s)
        assert swept_signed_distance(ob, pts).min() >= CLEARANCE - 1e-9
        for t in (0.0, 3.3, 17.0):
            assert signed_distance(at_time(ob, t), pts).min() >= CLEARANCE - 1e-9
        b_lo, b_hi = aabb(ob)
        # the one explicit allowance: NarrowGap's pillars run on through floor and ceiling
        axes = slice(0, 2) if spec.metadata.get("z_overhang") else slice(0, 3)
        assert np.all(b_lo[axes] >= lo[axes] - 1e-9) and np.all(b_hi[axes] <= hi[axes] + 1e-9)
        assert b_lo[2] < hi[2] and b_hi[2] > lo[2]  # it crosses the flight volume
    if name != "NarrowGap":
        assert not spec.metadata.get("z_overhang")


@pytest.mark.parametrize("seed", SEEDS)
def test_narrow_gap_geometry(seed):
    spec = make("NarrowGap", seed)
    a, b = sorted(spec.obstacles, key=lambda o: o.center[1])
    w, r = 1.0, 0.2
    gap = (b.center[1] - b.half_extents[1]) - (a.center[1] + a.half_extents[1])
    assert gap == pytest.approx(0.9, abs=1e-12)
    assert 2 * a.half_extents[0] == pytest.approx(w) and 2 * a.half_extents[1] == pytest.approx(w)
    assert ellipsoid_required_width(w, r) == pytest.approx(2 * r + w * (math.sqrt(3) - 1))
    assert ellipsoid_required_width(w, r) > gap > 2 * r
    # no way over (pillars through floor and ceiling) or around (bounds touch the outer faces)
    assert a.center[2] - a.half_extents[2] == pytest.approx(spec.bounds_min[2] - 2.0)
    assert a.center[2] + a.half_extents[2] == pytest.approx(spec.bounds_max[2] + 2.0)
    assert spec.metadata["z_overhang"] is True
    assert a.center[1] - a.half_extents[1] == pytest.approx(spec.bounds_min[1])
    assert b.center[1] + b.half_extents[1] == pytest.approx(spec.bounds_max[1])
    # start in line with one box, goal straight behind it (jitter a few cm)
    assert abs(spec.start_position[1] - a.center[1]) <= 0.05
    assert abs(spec.goal_position[1] - a.center[1]) <= 0.05
    assert spec.start_position[0] < a.center[0] < spec.goal_position[0]
    assert spec.metadata["gap_width"] == pytest.approx(0.9)


def test_narrow_gap_params_are_exact():
    spec = make("NarrowGap", 0, gap_width=0.6, box_width=1.5, box_height=2.0, jitter=0.0)
    a, b = sorted(spec.obstacles, key=lambda o: o.center[1])
    assert (b.center[1] - b.half_extents[1]) - (a.center[1] + a.half_extents[1]) == pytest.approx(
        0.6
    )
    assert a.half_extents == (0.75, 0.75, 2.0)  # from 2 m below the floor up to 2 m
    assert a.center[2] + a.half_extents[2] == pytest.approx(2.0)
    assert spec.start_position == (0.0, a.center[1], 1.5)
    flat = make("NarrowGap", 0, overhang=0.0, jitter=0.0)
    assert flat.obstacles[0].center[2] == 2.0 and flat.obstacles[0].half_extents[2] == 2.0
    assert "z_overhang" not in flat.metadata


def _inflated_ellipsoid_levels(spec, points, r):
    """min over boxes of (p - c)' E (p - c) for the issue's bounding ellipsoids: semi-axes
    sqrt(3) h + r along the box axes (yaw 0 here); < 1 inside the union."""
    levels = []
    for ob in spec.obstacles:
        a = math.sqrt(3.0) * np.asarray(ob.half_extents) + r
        levels.append(np.sum(((points - np.asarray(ob.center)) / a) ** 2, axis=1))
    return np.min(levels, axis=0)


@pytest.mark.parametrize("overhang", [2.0, 0.0])
def test_narrow_gap_closed_for_ellipsoids_at_every_flight_height(overhang):
    """With pillars through floor and ceiling the r-inflated bounding ellipsoids cover the
    whole crossing plane x = box centre inside the bounds shrunk by r (every path from the
    start side to the goal side crosses it); boxes ending at the floor leave a slit there."""
    r = 0.2
    spec = make("NarrowGap", 0, overhang=overhang, jitter=0.0)
    lo, hi = np.array(spec.bounds_min) + r, np.array(spec.bounds_max) - r
    y, z = np.meshgrid(np.linspace(lo[1], hi[1], 121), np.linspace(lo[2], hi[2], 181))
    plane = np.stack([np.full(y.size, spec.obstacles[0].center[0]), y.ravel(), z.ravel()], 1)
    level = _inflated_ellipsoid_levels(spec, plane, r).reshape(z.shape)
    if overhang > 0:
        assert level.max() < 0.9  # closed with margin (radially ~4 % inside)
    else:
        open_z = z[:, 0][(level > 1.0).any(axis=1)]
        assert open_z.size and open_z.min() == pytest.approx(lo[2])  # the floor-level slit
        assert np.all((open_z < 0.35) | (open_z > 4.0 - 0.35))


def test_narrow_gap_open_for_the_drone_at_every_flight_height():
    """The real 0.9 m gap: the mid-line between the boxes keeps 0.45 m > r = 0.2 m from
    both at every height the drone may fly."""
    r = 0.2
    spec = make("NarrowGap", 0, jitter=0.0)
    z = np.linspace(spec.bounds_min[2] + r, spec.bounds_max[2] - r, 50)
    x = np.linspace(4.0, 8.0, 41)
    X, Z = np.meshgrid(x, z)
    line = np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1)
    clear = np.min([signed_distance(ob, line) for ob in spec.obstacles], axis=0)
    assert clear.min() == pytest.approx(0.45, abs=1e-9)
    assert clear.min() > r


@pytest.mark.parametrize("name,param", [("Forest", "density"), ("Clutter", "density")])
def test_density_controls_obstacle_count(name, param):
    sparse = len(make(name, 0, **{param: 0.5 * getattr(default_params(name), param)}).obstacles)
    dense = len(make(name, 0, **{param: 1.5 * getattr(default_params(name), param)}).obstacles)
    assert dense > 1.5 * sparse > 0
    assert len(make(name, 0, **{param: 0}).obstacles) == 0


@pytest.mark.parametrize("seed", SEEDS)
def test_forest_trees_keep_their_gap(seed):
    spec = make("Forest", seed)
    p = default_params("Forest")
    assert len(spec.obstacles) == round(p.density * p.forest_length * 2 * p.half_width)
    c = np.array([t.center[:2] for t in spec.obstacles])
    r = np.array([t.radius for t in spec.obstacles])
    gaps = np.linalg.norm(c[:, None] - c[None], axis=2) - r[:, None] - r[None]
    np.fill_diagonal(gaps, np.inf)
    assert gaps.min() >= p.min_gap
    assert all(isinstance(t, Cylinder) and t.height == p.ceiling for t in spec.obstacles)


def test_window_opening_moves_with_the_seed_and_has_the_size():
    centres = set()
    for seed in SEEDS:
        spec = make("Window", seed, opening_width=1.2, opening_height=0.8)
        oy, oz = spec.metadata["opening_center"]
        centres.add((round(oy, 6), round(oz, 6)))
        x = spec.obstacles[0].center[0]
        probe = np.array([[x, oy, oz], [x, oy + 0.59, oz + 0.39], [x, oy + 0.61, oz]])
        sd = np.array(
            [min(signed_distance(o, probe[i])[0] for o in spec.obstacles) for i in range(3)]
        )
        assert sd[0] == pytest.approx(0.4) and sd[1] > 0 and sd[2] < 0
    assert len(centres) == len(SEEDS)


def test_bug_trap_blocks_the_straight_line():
    spec = make("BugTrap", 0)
    s, g = np.array(spec.start_position), np.array(spec.goal_position)
    line = s + np.linspace(0, 1, 400)[:, None] * (g - s)
    assert min(signed_distance(o, line).min() for o in spec.obstacles) < 0
    back = max(spec.obstacles, key=lambda o: o.half_extents[1])
    assert back.half_extents[1] + 1.0 < spec.bounds_max[1]  # a way around exists


def test_dynamic_obstacles_move():
    spec = make("Dynamic", 0)
    assert all(o.motion is not None for o in spec.obstacles)
    kinds = {o.motion.kind for o in spec.obstacles}
    assert kinds <= {PathKind.BOUNCE, PathKind.LINEAR}
    ob = spec.obstacles[0]
    assert at_time(ob, 1.0).center != ob.center


@pytest.mark.parametrize(
    "name,kwargs,match",
    [
        ("Nope", {}, "valid"),
        ("NarrowGap", {"gap": 1.0}, "gap_width"),
        ("NarrowGap", {"gap_width": -1}, "gap_width"),
        ("NarrowGap", {"gap_width": "wide"}, "gap_width"),
        ("NarrowGap", {"box_height": 10.0}, "box_height"),
        ("Forest", {"density": float("nan")}, "density"),
        ("Corridor", {"n_bends": 1.5}, "n_bends"),
        ("Clutter", {"size_max": 0.1}, "size_max"),
    ],
)
def test_bad_names_and_params_raise(name, kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        make(name, 0, **kwargs)


def test_int_params_and_int_seeds_are_accepted():
    assert make("NarrowGap", 0, gap_width=1) == make_scenario("NarrowGap", 0, gap_width=1.0)
    with pytest.raises(TypeError):
        make_scenario("NarrowGap", "seed")


# ---------------------------------------------------------------- signed distances


def test_signed_distance_box_with_yaw():
    box = Box((1.0, 2.0, 1.0), (1.0, 0.5, 0.5), yaw=math.pi / 2)  # long axis along world y
    pts = np.array([[1, 2, 1], [1, 4, 1], [2, 2, 1], [1.2, 2.8, 1.0], [2.5, 4.0, 2.5]])
    want = [-0.5, 1.0, 0.5, -0.2, math.sqrt(1.0**2 + 1.0**2 + 1.0**2)]
    np.testing.assert_allclose(signed_distance(box, pts), want, atol=1e-12)


def test_signed_distance_cylinder_and_sphere():
    cyl = Cylinder((0, 0, 1), 1.0, 2.0)
    pts = np.array([[0, 0, 1], [3, 0, 1], [0, 0, 2.5], [2, 0, 3], [0.5, 0, 1.9]])
    want = [-1.0, 2.0, 0.5, math.sqrt(2), -0.1]
    np.testing.assert_allclose(signed_distance(cyl, pts), want, atol=1e-12)
    sph = Sphere((1, 1, 1), 0.5)
    np.testing.assert_allclose(signed_distance(sph, [[1, 1, 1], [1, 1, 3]]), [-0.5, 1.5])


def test_signed_distance_matches_brute_force_on_random_points():
    """Against the distance to densely sampled surface points (outside) / inside check."""
    rng = np.random.default_rng(0)
    box = Box((0, 0, 0), (0.7, 0.4, 0.3), yaw=0.6)
    u = rng.uniform(-1, 1, size=(60_000, 3)) * np.array(box.half_extents)
    face = rng.integers(3, size=len(u))
    u[np.arange(len(u)), face] = (
        np.sign(rng.uniform(-1, 1, len(u))) * np.array(box.half_extents)[face]
    )
    c, s = math.cos(0.6), math.sin(0.6)
    surf = u @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    q = rng.uniform(-2, 2, size=(50, 3))
    sd = signed_distance(box, q)
    out = sd > 0
    brute = np.linalg.norm(q[out, None] - surf[None], axis=2).min(axis=1)
    np.testing.assert_allclose(sd[out], brute, atol=0.02)  # sample spacing ~1 cm


def test_motion_paths():
    bounce = Motion((0, 1.0, 0), PathKind.BOUNCE, extent=2.0)
    ob = Sphere((0, 0, 1), 0.3, motion=bounce)
    ys = [at_time(ob, t).center[1] for t in (0, 1, 2, 3, 4, 6, 8)]
    np.testing.assert_allclose(ys, [0, 1, 2, 1, 0, -2, 0], atol=1e-12)


def test_scenarios_package_does_not_import_pybullet():
    import subprocess
    import sys

    code = "import sys, sh_gym.scenarios; assert 'pybullet' not in sys.modules, 'pybullet imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_failed_draws_are_redrawn_deterministically_then_raise():
    from sh_gym.scenarios import NarrowGapParams, ScenarioGenerator
    from sh_gym.scenarios.builtin import MAX_ATTEMPTS, _Retry, narrow_gap

    def flaky(rng, p):
        if rng.random() < 0.7:  # most draws "fail"
            raise _Retry("unlucky")
        return narrow_gap(rng, p)

    gen = ScenarioGenerator("Flaky", NarrowGapParams, flaky)
    assert gen(np.random.default_rng(5)) == gen(np.random.default_rng(5))

    def hopeless(rng, p):
        raise _Retry("never")

    with pytest.raises(ScenarioError, match=f"{MAX_ATTEMPTS} draws"):
        ScenarioGenerator("Hopeless", NarrowGapParams, hopeless)(np.random.default_rng(0))


def test_dynamic_speed_scales_the_speeds_and_keeps_the_layout():
    base, fast = make("Dynamic", 3), make("Dynamic", 3, speed=1.2)
    assert [o.center for o in base.obstacles] == [o.center for o in fast.obstacles]
    for a, b in zip(base.obstacles, fast.obstacles, strict=True):
        assert b.motion.velocity[1] == pytest.approx(a.motion.velocity[1] * 1.2 / 0.8)
    assert make("Dynamic", 3, speed=0.8).obstacles == base.obstacles
    with pytest.raises(ScenarioError, match="speed"):
        make("Dynamic", 0, speed=-1.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_crowd_people_walk_both_ways_at_their_speeds_inside_the_bounds(seed):
    spec = make("Crowd", seed)
    p = default_params("Crowd")
    speeds = np.array([o.motion.velocity[1] for o in spec.obstacles])
    assert len(spec.obstacles) == round(p.density * 7.0 * 8.0)
    assert np.all((np.abs(speeds) >= p.speed_min) & (np.abs(speeds) <= p.speed_max))
    for o in spec.obstacles:
        assert o.motion.kind is PathKind.BOUNCE
        lo, hi = o.center[1] - o.motion.extent - o.radius, o.center[1] + o.motion.extent + o.radius
        assert lo >= spec.bounds_min[1] - 1e-9 and hi <= spec.bounds_max[1] + 1e-9
        assert o.center[2] == pytest.approx(o.height / 2)
    denser = make("Crowd", seed, density=0.3)
    assert len(denser.obstacles) > len(spec.obstacles)


def test_static_scenario_names_leave_out_every_scene_with_moving_obstacles():
    from sh_gym.scenarios import static_scenario_names

    static = static_scenario_names()
    assert "Dynamic" not in static and "Crowd" not in static
    assert {"NarrowGap", "Forest", "BugTrap", "Maze", "Rooms"} <= set(static)
    for name in static:  # judged at seed 0: check other seeds agree
        spec = make_scenario(name, np.random.default_rng(7))
        assert all(o.motion is None for o in spec.obstacles), name
