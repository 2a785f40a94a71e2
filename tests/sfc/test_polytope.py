"""The SFC polytope's two properties, without a simulator (random clouds) and on env scans.

Exclusion is checked exactly: the distance from each lidar point to the polytope is the
solution of a small QP (DAQP, the projection onto {A p <= b}), which must be at least the
inflation radius.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

pytest.importorskip("pydecomp")
from planners.sfc import DecompStatus, clip_normals, safe_polytope  # noqa: E402

R_INFL = 0.25  # agent radius 0.2 m + safety margin 0.05 m
TAU = 0.4233  # the default drone's closed-loop velocity time constant (s)
RADIUS = 4.2  # radius of concern (m)


def distance_to_polytope(A: np.ndarray, b: np.ndarray, q: np.ndarray) -> float:
    """Exact Euclidean distance (m) from q to {p : A p <= b} (a QP; 0 inside)."""
    import daqp

    H = np.eye(3)
    f = -np.asarray(q, dtype=float)
    lo = np.full(b.shape[0], -1e30)
    x, _, exitflag, _ = daqp.solve(H, f, np.ascontiguousarray(A), b.astype(float), lo)
    assert exitflag == 1, exitflag
    return float(np.linalg.norm(x - q))


def random_cloud(rng: np.random.Generator, n: int, p0: np.ndarray, r_min: float) -> np.ndarray:
    """n points around p0, uniform in a 10 m cube, none closer than r_min."""
    pts = p0 + rng.uniform(-5.0, 5.0, (4 * n, 3))
    pts = pts[np.linalg.norm(pts - p0, axis=1) > r_min]
    return pts[:n]


def check(poly, points: np.ndarray, p0: np.ndarray) -> None:
    assert poly.status in (DecompStatus.OK, DecompStatus.EMPTY), poly.status
    assert poly.contains(p0[None], margin=0.0)[0], poly.slack(p0[None])
    # Clipped to the radius of concern: every vertex within the clip polytope's reach, so
    # points beyond that reach plus R cannot touch it.
    assert poly.vertices is not None
    reach = float(np.max(np.linalg.norm(poly.vertices - p0, axis=1)))
    assert reach <= 1.24 * (RADIUS - R_INFL) + 1e-6
    near = points[np.linalg.norm(points - p0, axis=1) < reach + R_INFL]
    for q in near:  # the exact distance of every point that could touch it
        assert distance_to_polytope(poly.A, poly.b, q) >= R_INFL - 1e-7


@pytest.mark.parametrize("seed", range(12))
def test_random_clouds_contain_the_drone_and_exclude_every_inflated_point(seed):
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-1.0, 1.0, 3)
    pts = random_cloud(rng, int(rng.integers(20, 600)), p0, R_INFL + 0.02)
    end = p0 + rng.normal(size=3)
    poly = safe_polytope(pts, p0, end, R_INFL, RADIUS, keep_inside=0.05)
    check(poly, pts, p0)
    assert poly.n_faces <= 32


def test_a_point_just_beside_the_seed_segment_is_still_excluded_and_the_drone_kept():
    """DecompUtil's plane at a point next to the drone passes closer to it than R; the repair
    replaces it, so the drone stays inside by the keep-inside margin."""
    p0 = np.zeros(3)
    pts = np.array([[0.3, 0.32, 0.0], [2.0, -0.5, 0.0], [1.0, 1.0, 1.0]])
    poly = safe_polytope(pts, p0, np.array([1.5, 0.0, 0.0]), R_INFL, RADIUS, keep_inside=0.05)
    check(poly, pts, p0)
    assert poly.slack(p0[None])[0] >= 0.05 - 1e-12


def test_drone_within_the_inflation_radius_is_infeasible():
    p0 = np.zeros(3)
    pts = np.array([[0.2, 0.0, 0.0], [3.0, 0.0, 0.0]])
    poly = safe_polytope(pts, p0, np.array([1.0, 0.0, 0.0]), R_INFL, RADIUS)
    assert poly.status is DecompStatus.INFEASIBLE and poly.n_faces == 0


def test_no_points_gives_the_clip_polytope():
    p0 = np.array([1.0, 2.0, 3.0])
    poly = safe_polytope(np.zeros((0, 3)), p0, p0 + 1.0, R_INFL, RADIUS)
    assert poly.status is DecompStatus.EMPTY and poly.n_faces == 14
    np.testing.assert_allclose(poly.slack(p0[None]), RADIUS - R_INFL)
    assert np.allclose(np.linalg.norm(clip_normals(), axis=1), 1.0)


def test_non_finite_points_are_ignored_and_bad_arguments_raise():
    p0 = np.zeros(3)
    pts = np.array([[np.nan, 0.0, 0.0], [2.0, 0.0, 0.0]])
    poly = safe_polytope(pts, p0, np.array([1.0, 0.0, 0.0]), R_INFL, RADIUS)
    check(poly, pts[1:], p0)
    with pytest.raises(ValueError, match="inflation"):
        safe_polytope(pts, p0, p0 + 1, -0.1, RADIUS)
    with pytest.raises(ValueError, match="radius"):
        safe_polytope(pts, p0, p0 + 1, R_INFL, 0.2)
    with pytest.raises(ValueError, match="max_faces"):
        safe_polytope(pts, p0, p0 + 1, R_INFL, RADIUS, max_faces=4)
    with pytest.raises(ValueError, match="seed"):
        safe_polytope(pts, p0, p0, R_INFL, RADIUS)


def test_missing_pydecomp_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pydecomp", None)  # import pydecomp -> ImportError
    with pytest.raises(ImportError, match=r"sh-gym\[sfc\]"):
        safe_polytope(np.array([[2.0, 0.0, 0.0]]), np.zeros(3), np.ones(3), R_INFL, RADIUS)


def test_padded_rows_are_inactive():
    p0 = np.zeros(3)
    poly = safe_polytope(np.array([[2.0, 0.0, 0.0]]), p0, np.ones(3), R_INFL, RADIUS)
    A, b = poly.padded(40)
    assert A.shape == (40, 3) and b.shape == (40,)
    assert np.all(b[poly.n_faces :] - A[poly.n_faces :] @ np.full(3, 50.0) > 0)
    with pytest.raises(ValueError, match="max_faces"):
        poly.padded(poly.n_faces - 1)


SCANS = [("NarrowGap", 0), ("Window", 1), ("Forest", 2), ("Clutter", 3), ("Corridor", 4)]


@pytest.mark.parametrize("scenario,seed", SCANS)
def test_env_scans_along_an_episode(scenario, seed):
    """Scans from the real env at the start and along a goal-seeking run (10 steps)."""
    gym = pytest.importorskip("gymnasium")
    import sh_gym  # noqa: F401
    from sh_gym.contract import lidar_points

    env = gym.make(f"ShGym/{scenario}-v1")
    obs, _ = env.reset(seed=seed)
    iface = env.unwrapped.planner_interface()
    try:
        for _ in range(10):
            p0 = np.asarray(obs["state"][0:3], dtype=float)
            hit = obs["lidar"] < iface.lidar.max_range * (1 - 1e-6)
            pts = lidar_points(obs, iface.lidar, frame="world")[hit].astype(float)
            goal = p0 + obs["goal"]
            end = p0 + (goal - p0) / np.linalg.norm(goal - p0)
            poly = safe_polytope(pts, p0, end, R_INFL, RADIUS, keep_inside=0.05)
            check(poly, pts, p0)
            obs, *_ = env.step(np.array([0.3, 0.0, 0.0, 0.0], dtype=np.float32))
    finally:
        env.close()


def test_tilted_normal_is_nearest_the_preferred_one_that_leaves_the_clearance():
    from planners.sfc.polytope import tilted_normal

    rng = np.random.default_rng(0)
    for _ in range(50):
        w = rng.normal(size=3) * 2.0
        pref = rng.normal(size=3)
        pref /= np.linalg.norm(pref)
        c = 0.3
        n = tilted_normal(w, pref, c)
        assert np.isclose(np.linalg.norm(n), 1.0)
        if np.linalg.norm(w) <= c:
            np.testing.assert_allclose(n, w / np.linalg.norm(w))
            continue
        assert n @ w >= c - 1e-9
        # no unit vector meeting the constraint is nearer the preferred one
        cand = rng.normal(size=(4000, 3))
        cand /= np.linalg.norm(cand, axis=1, keepdims=True)
        ok = cand @ w >= c
        assert np.all(cand[ok] @ pref <= n @ pref + 1e-9)


def braking_shortfalls(poly, points, p0, v, keep, tau=TAU):
    """Faces (indices) leaving the drone less than keep + tau * max(0, n . v) that are not
    radial planes at a point too near for that room (the only allowed exception)."""
    room = keep + tau * np.maximum(0.0, poly.A @ v)
    slack = poly.b - poly.A @ p0
    rel = points - p0
    u = rel / np.linalg.norm(rel, axis=1, keepdims=True)
    out = []
    for j in np.flatnonzero(slack < room - 1e-7):
        k = int(np.argmax(u @ poly.A[j]))
        radial = (
            u[k] @ poly.A[j] > 1 - 1e-9 and abs(poly.A[j] @ points[k] - R_INFL - poly.b[j]) < 1e-9
        )
        if not radial:
            out.append(j)
    return out


def test_repaired_faces_leave_the_braking_room_into_them():
    """Every face leaves the drone keep_inside + tau * max(0, n . v) inside (or is radial at a
    point too near for it), the exclusion still holds, and at rest the polytope is the one
    without braking room. Random clouds and velocities (0.5 to 2 m/s); in about a third of
    them the polytope without braking room leaves some face short (asserted: not vacuous)."""
    keep, short_without = 0.05, 0
    for seed in range(40):
        rng = np.random.default_rng(100 + seed)
        p0 = rng.uniform(-1.0, 1.0, 3)
        v = rng.normal(size=3)
        v *= rng.uniform(0.5, 2.0) / np.linalg.norm(v)
        pts = random_cloud(rng, int(rng.integers(100, 600)), p0, R_INFL + keep + 0.02)
        end = p0 + rng.normal(size=3)
        poly = safe_polytope(pts, p0, end, R_INFL, RADIUS, keep, velocity=v, braking_time=TAU)
        without = safe_polytope(pts, p0, end, R_INFL, RADIUS, keep)
        if seed < 6:  # the exact exclusion check is slow: a few clouds suffice
            check(poly, pts, p0)
        assert poly.status is DecompStatus.OK
        assert braking_shortfalls(poly, pts, p0, v, keep) == [], seed
        short_without += len(braking_shortfalls(without, pts, p0, v, keep)) > 0
        at_rest = safe_polytope(
            pts, p0, end, R_INFL, RADIUS, keep, velocity=np.zeros(3), braking_time=TAU
        )
        np.testing.assert_array_equal(at_rest.A, without.A)
        np.testing.assert_array_equal(at_rest.b, without.b)
    assert short_without >= 8, short_without


def test_sampling_margin_is_sh_mpcs_formula_on_every_slack():
    """With spacing delta and scale k, every face's slack at the drone is SH-MPC's shortened
    free distance (`angular_margin`: s - k s delta) of the polytope built for the room
    divided by 1 - k delta: so the room still holds, the faces keep their normals (the
    openings), the exclusion still holds, and the polytope shrinks towards the drone."""
    from planners.sh.preprocess import angular_margin

    delta, k, keep = 0.136, 2.0, 0.05
    shrink = 1 - k * delta
    for seed in range(6):
        rng = np.random.default_rng(200 + seed)
        p0 = rng.uniform(-1.0, 1.0, 3)
        v = rng.normal(size=3)
        pts = random_cloud(rng, int(rng.integers(100, 600)), p0, R_INFL + keep + 0.02)
        end = p0 + rng.normal(size=3)
        kw = dict(velocity=v, braking_time=TAU)
        poly = safe_polytope(
            pts, p0, end, R_INFL, RADIUS, keep, **kw, spacing=delta, margin_scale=k
        )
        base = safe_polytope(
            pts, p0, end, R_INFL, RADIUS, keep / shrink, velocity=v, braking_time=TAU / shrink
        )
        np.testing.assert_array_equal(poly.A, base.A)
        slack = poly.b - poly.A @ p0
        np.testing.assert_allclose(
            slack, angular_margin(base.b - base.A @ p0, delta, k), atol=1e-12
        )
        assert braking_shortfalls(base, pts, p0, v, keep / shrink, TAU / shrink) == [], seed
        check(poly, pts, p0)
        assert poly.info["shrink"] == pytest.approx(shrink)
    with pytest.raises(ValueError, match="margin_scale"):
        safe_polytope(pts, p0, end, R_INFL, RADIUS, spacing=0.5, margin_scale=2.0)
    with pytest.raises(ValueError, match="spacing"):
        safe_polytope(pts, p0, end, R_INFL, RADIUS, spacing=-0.1, margin_scale=2.0)


def test_braking_room_arguments_are_checked():
    pts = np.array([[2.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="braking_time"):
        safe_polytope(pts, np.zeros(3), np.ones(3), R_INFL, RADIUS, braking_time=-0.1)
    with pytest.raises(ValueError, match="velocity"):
        safe_polytope(pts, np.zeros(3), np.ones(3), R_INFL, RADIUS, velocity=[np.nan, 0, 0])


def test_sampling_margin_leaves_the_plan_margin_where_the_drone_stands():
    """A hit 0.055 m beyond R ahead: its radial plane leaves 0.055 m, which the margin
    (x 0.728) would cut to 0.040 m, under the 5 cm plan margin, so the MPC could not even
    stay put; the face keeps min(slack, keep_inside) = 0.05 m instead, and still excludes."""
    p0 = np.zeros(3)
    pts = np.array([[R_INFL + 0.055, 0.0, 0.0], [2.0, 1.5, 0.0], [1.0, -2.0, 1.0]])
    poly = safe_polytope(
        pts, p0, np.array([1.0, 0.3, 0.0]), R_INFL, RADIUS, 0.05, spacing=0.136, margin_scale=2.0
    )
    check(poly, pts, p0)
    assert poly.slack(p0[None])[0] == pytest.approx(0.05, abs=1e-12)
