"""Every registered obstacle primitive, tested the same way (parametrised over the registry).

Random instances come from each primitive's own `FIELDS`, so a new primitive that is
registered is covered here with no new test code: the file format (round trip, bad
fields), the exact ray caster (hits on the surface, nothing crossed before, culling,
agreement with PyBullet's rayTestBatch within its ~1 mm tolerance, see
tests/test_raycast.py), the exact signed distance (against brute force and against
PyBullet's closest points), bounding volumes, plot outlines, motion, and the env.
"""

from __future__ import annotations

import ast
import copy
import json
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from matplotlib.path import Path as MplPath
from pybullet_utils.bullet_client import BulletClient

from planners.ellipsoid.geometry import bounding_ellipsoid
from sh_gym.scenarios import Capsule, load_scenario, scenario_to_dict
from sh_gym.scenarios.geometry import aabb, bounding_radius, min_signed_distance, signed_distance
from sh_gym.scenarios.primitives import (
    PRIMITIVES,
    FieldKind,
    Primitive,
    obstacle_from_record,
    obstacle_record,
    primitive_class,
)
from sh_gym.scenarios.primitives.capsule import min_volume_spheroid
from sh_gym.scenarios.types import Motion, PathKind, ScenarioError, at_time
from sh_gym.sim.bodies import create_floor, create_obstacle_bodies
from sh_gym.sim.lidar import pybullet_cast
from sh_gym.sim.raycast import PrimitiveRaycaster
from tests.test_raycast import BULLET_EPS, BULLET_TOL, closest_approach, random_dirs, unit

TYPES = sorted(PRIMITIVES)
ROOT = Path(__file__).resolve().parents[1]


def random_primitive(cls, rng, center=None, motion=None):
    """An instance drawn from the class's file-format fields (sizes 0.15-1.0 m)."""
    kw = {}
    for f in cls.FIELDS:
        if f.kind is FieldKind.VEC3:
            kw[f.name] = tuple(rng.uniform(-3.0, 3.0, 3))
        elif f.kind is FieldKind.POSITIVE_VEC3:
            kw[f.name] = tuple(rng.uniform(0.15, 1.0, 3))
        elif f.kind is FieldKind.POSITIVE:
            kw[f.name] = float(rng.uniform(0.15, 1.0))
        else:
            kw[f.name] = float(rng.uniform(-np.pi, np.pi))
    if center is not None:
        kw["center"] = tuple(center)
    return cls(**kw, motion=motion)


def scene(kind, rng, n=8):
    """n primitives of one type, centres spread over a 10 m square at 0.5-3 m height."""
    cls = PRIMITIVES[kind]
    return [
        random_primitive(cls, rng, (rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(0.5, 3.0)))
        for _ in range(n)
    ]


def free_origin(rng, obs, margin=0.05):
    while True:
        o = np.array([0.0, 0.0, 1.5]) + rng.uniform([-5, -5, -1.0], [5, 5, 1.5])
        if min_signed_distance(obs, o)[0] > margin:
            return o


@pytest.fixture
def client():
    c = BulletClient(p.DIRECT)
    yield c
    c.disconnect()


# ---------------------------------------------------------------- the registry


@pytest.mark.parametrize("kind", TYPES)
def test_registered_classes_meet_the_protocol(kind):
    cls = primitive_class(kind)
    ob = random_primitive(cls, np.random.default_rng(0))
    assert isinstance(ob, Primitive) and cls.TYPE == kind
    assert cls.FIELDS[0].name == "center"
    assert len(cls.COLOR) == 4
    with pytest.raises(ScenarioError, match="valid: \\['box'"):
        primitive_class("cube")


def test_unregistered_objects_are_refused():
    class Fake:
        center = (0.0, 0.0, 1.0)
        motion = None

    with pytest.raises(TypeError, match="unknown obstacle type Fake"):
        signed_distance(Fake(), [0, 0, 0])
    with pytest.raises(TypeError, match="unknown obstacle type"):
        PrimitiveRaycaster([Fake()])


# ---------------------------------------------------------------- file format


def _doc(obstacle_dicts):
    return {
        "name": "prim",
        "start": {"position": [-8.0, 0.0, 1.5]},
        "goal": {"position": [8.0, 0.0, 1.5]},
        "obstacles": obstacle_dicts,
    }


@pytest.mark.parametrize("kind", TYPES)
def test_round_trip_through_the_file_format(kind):
    rng = np.random.default_rng(1)
    mover = Motion((0.0, 0.3, 0.0), PathKind.BOUNCE, 1.5)
    obs = tuple(scene(kind, rng, 3)) + (
        random_primitive(PRIMITIVES[kind], rng, (0.0, 4.0, 2.0), motion=mover),
    )
    written = [
        {"type": kind, **{f.name: _json(getattr(o, f.name)) for f in o.FIELDS}}
        | ({"velocity": [0.0, 0.3, 0.0], "path": "bounce", "extent": 1.5} if o.motion else {})
        for o in obs
    ]
    loaded = load_scenario(_doc(written))
    assert loaded.obstacles == obs
    assert scenario_to_dict(loaded)["obstacles"] == written
    again = load_scenario(scenario_to_dict(loaded))
    assert again.obstacles == obs and scenario_to_dict(again) == scenario_to_dict(loaded)
    # the rollout's record format (saved trajectories) round-trips too
    assert tuple(obstacle_from_record(obstacle_record(o)) for o in obs) == obs


def _json(v):
    return list(v) if isinstance(v, tuple) else v


@pytest.mark.parametrize("kind", TYPES)
def test_optional_fields_default_and_bad_fields_name_the_field(kind):
    cls = PRIMITIVES[kind]
    ob = random_primitive(cls, np.random.default_rng(2), (0.0, 3.0, 1.5))
    good = {"type": kind, **{f.name: _json(getattr(ob, f.name)) for f in cls.FIELDS}}
    minimal = {k: v for k, v in good.items() if k == "type" or _field(cls, k).default is None}
    got = load_scenario(_doc([minimal])).obstacles[0]
    for f in cls.FIELDS:
        if f.default is not None:
            assert getattr(got, f.name) == f.default
    for f in cls.FIELDS:
        where = f"obstacles\\[0\\]\\.{f.name}"
        bad_values = ["x", None, [1, 2]] if f.kind is not FieldKind.NUMBER else ["x", None]
        if f.kind in (FieldKind.POSITIVE, FieldKind.POSITIVE_VEC3):
            bad_values += [0.0 if f.kind is FieldKind.POSITIVE else [1.0, 0.0, 1.0], -1]
        if f.kind in (FieldKind.VEC3, FieldKind.POSITIVE_VEC3):
            bad_values += [[1.0, float("nan"), 1.0], 5.0]
        for bad in bad_values:
            doc = copy.deepcopy(good)
            doc[f.name] = bad
            with pytest.raises(ScenarioError, match=where):
                load_scenario(_doc([doc]))
        if f.default is None:
            doc = {k: v for k, v in good.items() if k != f.name}
            with pytest.raises(ScenarioError, match=f"{where}: missing required field"):
                load_scenario(_doc([doc]))
    with pytest.raises(ScenarioError, match="obstacles\\[0\\]\\.colour: unknown key"):
        load_scenario(_doc([good | {"colour": "red"}]))


def _field(cls, name):
    return next(f for f in cls.FIELDS if f.name == name)


@pytest.mark.parametrize("kind", TYPES)
def test_start_inside_an_obstacle_is_refused(kind):
    cls = PRIMITIVES[kind]
    ob = random_primitive(cls, np.random.default_rng(3), (-8.0, 0.0, 1.5))
    good = {"type": kind, **{f.name: _json(getattr(ob, f.name)) for f in cls.FIELDS}}
    with pytest.raises(ScenarioError, match="start.position.*inside obstacles\\[0\\]"):
        load_scenario(_doc([good]))


# ---------------------------------------------------------------- exact ray casting


@pytest.mark.parametrize("kind", TYPES)
@pytest.mark.parametrize("seed", range(2))
def test_hits_lie_on_the_surface_and_nothing_is_crossed_before(kind, seed):
    rng = np.random.default_rng(seed)
    obs = scene(kind, rng)
    o = free_origin(rng, obs)
    d = random_dirs(rng, 800)
    t = PrimitiveRaycaster(obs).cast(o, d, 12.0)
    hit = np.isfinite(t)
    assert hit.sum() > 100
    pts = o + t[hit, None] * d[hit]
    surface = np.minimum(min_signed_distance(obs, pts), pts[:, 2])
    np.testing.assert_allclose(surface, 0.0, atol=1e-9)
    frac = np.linspace(0.0, 0.999, 60)
    reach = np.where(hit, t, 12.0)
    s = (o + (frac[None, :, None] * reach[:, None, None]) * d[:, None, :]).reshape(-1, 3)
    assert np.all(np.minimum(min_signed_distance(obs, s), s[:, 2]) > -1e-9)


@pytest.mark.parametrize("kind", TYPES)
def test_culling_does_not_change_results(kind):
    rng = np.random.default_rng(7)
    obs = scene(kind, rng, 25)
    o = free_origin(rng, obs)
    d = random_dirs(rng, 1500)
    fast = PrimitiveRaycaster(obs).cast(o, d, 6.0)
    brute = np.full(len(d), np.inf)
    for ob in obs:
        np.minimum(brute, PrimitiveRaycaster([ob], floor=False).cast(o, d), out=brute)
    np.minimum(brute, PrimitiveRaycaster([], floor=True).cast(o, d), out=brute)
    brute[brute > 6.0] = np.inf
    np.testing.assert_array_equal(fast, brute)


@pytest.mark.parametrize("kind", TYPES)
def test_origin_inside_gives_zero_and_axis_rays_give_no_nan(kind):
    ob = random_primitive(PRIMITIVES[kind], np.random.default_rng(4), (0.0, 0.0, 2.0))
    axes = unit(np.vstack([np.eye(3), -np.eye(3)]))
    np.testing.assert_array_equal(PrimitiveRaycaster([ob]).cast(ob.center, axes, 10.0), 0.0)
    for o in ([0.0, 0.0, 5.0], [4.0, 0.0, 2.0], [0.0, -4.0, 2.0]):
        t = PrimitiveRaycaster([ob], floor=False).cast(o, axes, 10.0)
        assert not np.any(np.isnan(t))
        assert np.isfinite(t).sum() == 1  # exactly the ray towards the centre hits


@pytest.mark.parametrize("kind", TYPES)
@pytest.mark.parametrize("seed", range(3))
def test_caster_agrees_with_ray_test_batch(client, kind, seed):
    """The same checks and tolerances as tests/test_raycast.py, one primitive type."""
    rng = np.random.default_rng(100 + seed)
    obs = scene(kind, rng, 10)
    create_floor(client)
    create_obstacle_bodies(client, obs)
    o = free_origin(rng, obs)
    d = random_dirs(rng, 2000)
    R = 10.0
    mine = PrimitiveRaycaster(obs).cast(o, d, R)
    bullet = pybullet_cast(client, o, d, R)
    both = np.isfinite(mine) & np.isfinite(bullet)
    assert both.sum() > 500  # enough hits on the obstacles and the floor to compare
    pts = o + bullet[both, None] * d[both]
    sd = np.minimum(min_signed_distance(obs, pts), pts[:, 2])
    assert np.abs(sd).max() < BULLET_TOL + 1e-6
    assert np.mean(sd < -BULLET_EPS) < 0.01
    err = np.abs(mine[both] - bullet[both])
    assert np.mean(err <= 1e-3) >= 0.93, f"only {np.mean(err <= 1e-3):.3f} within 1 mm"
    assert np.median(err) < 1e-4
    for i in np.flatnonzero(np.isfinite(mine) != np.isfinite(bullet)):
        reach = min(mine[i], bullet[i]) + 1e-3
        gap = min(closest_approach(ob, o, d[i], reach) for ob in obs)
        assert abs(gap) <= BULLET_TOL + 1e-6, f"ray {i}: disagrees {gap * 1e3:.3f} mm off"


# ---------------------------------------------------------------- signed distance, volumes


def surface_points(ob, rng, n=40_000):
    """Exact surface points: hits of rays cast inwards from a sphere round the obstacle."""
    R = ob.bounding_radius() + 0.5
    o = np.asarray(ob.center) + R * random_dirs(rng, 400)
    out = []
    for origin in o:
        target = np.asarray(ob.center) + rng.uniform(-1, 1, (n // 400, 3)) * ob.aabb_half_extents()
        d = unit(target - origin)
        t = PrimitiveRaycaster([ob], floor=False).cast(origin, d)
        out.append(origin + t[np.isfinite(t), None] * d[np.isfinite(t)])
    return np.concatenate(out)


@pytest.mark.parametrize("kind", TYPES)
def test_signed_distance_against_brute_force_and_pybullet(client, kind):
    rng = np.random.default_rng(5)
    ob = random_primitive(PRIMITIVES[kind], rng, (0.0, 0.0, 2.0))
    surf = surface_points(ob, rng)
    q = np.asarray(ob.center) + rng.uniform(-2, 2, (60, 3))
    sd = signed_distance(ob, q)
    out = sd > 0.02
    brute = np.linalg.norm(q[out, None] - surf[None], axis=2).min(axis=1)
    assert np.all(sd[out] <= brute + 1e-9)  # samples are on the surface: never nearer
    assert np.all(brute - sd[out] < 0.03)  # sample spacing ~2-3 cm
    # PyBullet's closest points (GJK) from a 1 mm probe sphere, outside the obstacle
    (body,) = create_obstacle_bodies(client, [ob], visual=False)
    probe = client.createMultiBody(0.0, client.createCollisionShape(p.GEOM_SPHERE, radius=1e-3))
    for qi, sdi in zip(q[out], sd[out], strict=True):
        client.resetBasePositionAndOrientation(probe, qi.tolist(), (0, 0, 0, 1))
        (pt,) = client.getClosestPoints(probe, body, 5.0)[:1]
        assert pt[8] + 1e-3 == pytest.approx(sdi, abs=1e-3)
    # inside: negative, and deeper than nothing
    inside = np.asarray(ob.center) + 0.3 * rng.uniform(-1, 1, (200, 3)) * ob.aabb_half_extents()
    sdin = signed_distance(ob, inside)
    assert np.any(sdin < 0)
    assert np.all(np.abs(sdin[sdin < 0]) <= ob.bounding_radius())


@pytest.mark.parametrize("kind", TYPES)
def test_bounding_volumes_and_outline_contain_the_surface(kind):
    rng = np.random.default_rng(6)
    ob = random_primitive(PRIMITIVES[kind], rng, (1.0, -2.0, 2.5))
    surf = surface_points(ob, rng, 8000)
    c = np.asarray(ob.center)
    assert np.linalg.norm(surf - c, axis=1).max() <= bounding_radius(ob) + 1e-9
    lo, hi = aabb(ob)
    assert np.all(surf >= lo - 1e-9) and np.all(surf <= hi + 1e-9)
    # the box is tight: the surface reaches within 2 cm of each face (dense samples)
    assert np.all(surf.min(axis=0) - lo < 0.05) and np.all(hi - surf.max(axis=0) < 0.05)
    e = bounding_ellipsoid(ob)
    assert e.level(surf).max() <= 1.0 + 1e-9
    for r, mode in ((0.2, "axes"), (0.2, "minkowski")):
        assert bounding_ellipsoid(ob, r, mode).contains(surf).all()
    # the outlines contain the projections; polygons inscribe round parts (0.1 % of r
    # short), so the points are pulled 1 % towards the centre (the shapes are star-shaped)
    for plane, k in (("xy", [0, 1]), ("xz", [0, 2])):
        poly = MplPath(ob.outline(plane))
        pts = c[k] + 0.99 * (surf[:, k] - c[k])
        assert poly.contains_points(pts).all(), plane
        # and it is no bigger: its vertices lie on the projection's boundary (within 2 cm)
        verts = ob.outline(plane)
        near = np.linalg.norm(verts[:, None] - surf[None, :, k], axis=2).min(axis=1)
        assert near.max() < 0.05, plane


@pytest.mark.parametrize("kind", TYPES)
def test_at_time_moves_only_the_centre(kind):
    rng = np.random.default_rng(8)
    m = Motion((0.5, -0.2, 0.1))
    ob = random_primitive(PRIMITIVES[kind], rng, (0.0, 0.0, 2.0), motion=m)
    later = at_time(ob, 2.0)
    np.testing.assert_allclose(later.center, (1.0, -0.4, 2.2), atol=1e-12)
    q = rng.uniform(-2, 2, (50, 3))
    np.testing.assert_allclose(
        signed_distance(later, q), signed_distance(ob, q - (1.0, -0.4, 0.2)), atol=1e-12
    )


# ---------------------------------------------------------------- the capsule, specifically


def test_capsule_closed_form_cases():
    cap = Capsule((0.0, 0.0, 2.0), radius=0.3, half_length=1.0, yaw=0.0, tilt=np.pi / 2)
    np.testing.assert_allclose(cap.axis, (1.0, 0.0, 0.0), atol=1e-15)
    dirs = unit([[1, 0, 0], [0, 1, 0], [0, 0, -1]])
    t = PrimitiveRaycaster([cap], floor=False).cast((-3.0, 0.0, 2.0), dirs[:1])
    assert t[0] == pytest.approx(3.0 - 1.3, abs=1e-12)  # along the axis: the cap's tip
    t = PrimitiveRaycaster([cap], floor=False).cast((0.5, -2.0, 2.0), dirs[1:2])
    assert t[0] == pytest.approx(2.0 - 0.3, abs=1e-12)  # across: the side
    t = PrimitiveRaycaster([cap], floor=False).cast((1.2, 0.0, 4.0), dirs[2:])
    assert t[0] == pytest.approx(2.0 - np.sqrt(0.3**2 - 0.2**2), abs=1e-12)  # end sphere
    assert signed_distance(cap, [[2.0, 0.0, 2.0], [0.0, 0.0, 2.5], [0.0, 0.0, 2.0]]) == (
        pytest.approx([0.7, -0.1 + 0.3, -0.3])
    )
    # upright by default; the body's axis (local z turned by the quaternion) is u
    up = Capsule((0.0, 0.0, 2.0), 0.2, 0.5)
    np.testing.assert_array_equal(up.axis, (0.0, 0.0, 1.0))
    for yaw, tilt in ((0.3, 0.9), (-2.0, 2.5), (1.0, -0.4)):
        c = Capsule((0.0, 0.0, 2.0), 0.2, 0.5, yaw=yaw, tilt=tilt)
        R = np.array(p.getMatrixFromQuaternion(c.orientation())).reshape(3, 3)
        np.testing.assert_allclose(R[:, 2], c.axis, atol=1e-12)
        np.testing.assert_allclose(c.rotation(), R, atol=1e-12)
    with pytest.raises(ScenarioError, match="half_length"):
        Capsule((0, 0, 1), 0.2, 0.0)
    with pytest.raises(ScenarioError, match="tilt"):
        Capsule((0, 0, 1), 0.2, 0.5, tilt=float("nan"))


@pytest.mark.parametrize("half_length, radius", [(0.5, 0.5), (1.0, 0.2), (0.3, 0.9)])
def test_capsule_bounding_spheroid_is_the_smallest(half_length, radius):
    """Against brute force: a grid of axial semi-axes c, each with the least lateral a
    that holds every cap point (dense x = cos angle); no spheroid about the axis that
    contains the capsule has a smaller volume a^2 c."""
    a, c = min_volume_spheroid(half_length, radius)
    ell, r = half_length, radius
    x = np.linspace(0.0, 1.0, 20001)
    lateral, axial = r * np.sqrt(1.0 - x * x), ell + r * x  # cap points (across, along)
    assert np.max((lateral / a) ** 2 + (axial / c) ** 2) <= 1.0
    best = np.inf
    for cc in np.linspace(ell + r, 3.0 * (ell + r), 401)[1:]:
        den = 1.0 - (axial / cc) ** 2
        a2 = np.max(np.where(den > 0, lateral**2 / np.maximum(den, 1e-300), np.inf))
        best = min(best, a2 * cc)
    assert a * a * c <= best * (1 + 1e-9)
    assert a * a * c >= best * (1 - 2e-3)  # the brute-force grid is 0.5 % apart in c
    # far smaller than the circumscribed cylinder's ellipsoid; a short one is nearly a sphere
    assert a * a * c < 0.9 * 1.5 * r * r * np.sqrt(3.0) * (ell + r)
    np.testing.assert_allclose(min_volume_spheroid(1e-7, radius), (radius, radius), rtol=1e-4)


def test_capsule_scenario_file_loads_into_the_env_and_collisions_are_detected(tmp_path):
    """A JSON scenario with a lying capsule across the path: the env builds it, the
    lidar sees it where the exact caster says, and flying into it is a collision."""
    from sh_gym.envs import DroneNavEnv

    path = tmp_path / "capsule.json"
    doc = _doc(
        [
            {
                "type": "capsule",
                "center": [3.0, 0.0, 1.5],
                "radius": 0.3,
                "half_length": 1.5,
                "yaw": np.pi / 2,
                "tilt": np.pi / 2,
            }
        ]
    )
    doc["start"]["position"] = [0.0, 0.0, 1.5]
    doc["goal"]["position"] = [6.0, 0.0, 1.5]
    path.write_text(json.dumps(doc))
    spec = load_scenario(path)
    (cap,) = spec.obstacles
    assert isinstance(cap, Capsule)
    np.testing.assert_allclose(cap.axis, (0.0, 1.0, 0.0), atol=1e-15)
    env = DroneNavEnv(scenario=spec)
    try:
        obs, info = env.reset(seed=0)
        assert info["min_clearance"] == pytest.approx(3.0 - 0.3 - 0.1385, abs=5e-3)
        for _ in range(80):
            obs, _, term, trunc, info = env.step(env.action_scaling.to_action([1.5, 0, 0]))
            if term or trunc:
                break
        assert term and info["collision"] and not info["is_success"]
        assert obs["state"][0] == pytest.approx(2.7 - 0.14, abs=0.08)
    finally:
        env.close()


# ---------------------------------------------------------------- no type dispatch elsewhere


def _dispatch_sites(tree: ast.AST, names: set[str], types: set[str]) -> list[int]:
    exported = {  # the names in `__all__` lists are exports, not dispatch
        id(c)
        for node in ast.walk(tree)
        if isinstance(node, ast.Assign)
        and any(getattr(t, "id", None) == "__all__" for t in node.targets)
        for c in ast.walk(node.value)
    }
    lines = []
    for node in ast.walk(tree):
        if id(node) in exported:
            continue
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "isinstance":
            arg = node.args[1] if len(node.args) > 1 else None
            used = {n.id for n in ast.walk(arg) if isinstance(n, ast.Name)} if arg else set()
            if used & names:
                lines.append(node.lineno)
        if isinstance(node, ast.Constant) and node.value in names:
            lines.append(node.lineno)  # class-name strings ("Box") compared or looked up
        if isinstance(node, ast.Compare):  # kind == "box", kind in ("cylinder", "sphere")
            consts = {
                c.value
                for x in node.comparators
                for c in ast.walk(x)
                if isinstance(c, ast.Constant) and isinstance(c.value, str)
            }
            if consts & types:
                lines.append(node.lineno)
        if isinstance(node, ast.Dict):  # {"box": ..., "cylinder": ...} lookup tables
            keys = {k.value for k in node.keys if isinstance(k, ast.Constant)}
            if len(keys & types) >= 2:
                lines.append(node.lineno)
        if (
            isinstance(node, ast.Attribute)
            and node.attr == "__name__"
            and isinstance(node.value, ast.Call)
            and getattr(node.value.func, "id", None) == "type"
        ):
            lines.append(node.lineno)
    return lines


def dispatch_offenders(root: Path) -> list[str]:
    """`file:line` of every type dispatch on primitives under `root` (see the test)."""
    names = {cls.__name__ for cls in PRIMITIVES.values()}
    offenders = []
    types = set(PRIMITIVES)
    for pkg in ("sh_gym", "planners", "evaluation", "benchmarks"):
        for f in sorted((root / pkg).rglob("*.py")):
            if "primitives" in f.relative_to(root).parts:
                continue
            tree = ast.parse(f.read_text(encoding="utf-8"))
            strings = _formatted_value_lines(tree)
            for line in _dispatch_sites(tree, names, types):
                if line not in strings:
                    offenders.append(f"{f.relative_to(root)}:{line}")
    return offenders


def test_no_type_dispatch_on_primitives_outside_their_package():
    """isinstance on a primitive class, its class name as a string, or `type(x).__name__`
    outside a message do not occur in sh_gym, planners, evaluation or benchmarks outside
    sh_gym/scenarios/primitives (the registry and the Primitive protocol replace them)."""
    offenders = dispatch_offenders(ROOT)
    assert not offenders, f"type dispatch on primitives: {offenders}"


def _formatted_value_lines(tree: ast.AST) -> set[int]:
    """Lines of f-strings, where `type(x).__name__` only names a type in a message (every
    line an f-string spans: implicit concatenation puts its parts on several lines)."""
    return {
        line
        for n in ast.walk(tree)
        if isinstance(n, ast.JoinedStr)
        for line in range(n.lineno, (n.end_lineno or n.lineno) + 1)
    }
