"""The ellipsoid constraint factories, evaluated numerically through their CasADi graphs."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from planners.ellipsoid.constraints import (
    DisjunctiveConstraint,
    EllipsoidConstraint,
    TangentConstraint,
    smooth_max_margin,
    smooth_max_margin_casadi,
)
from planners.ellipsoid.geometry import Ellipsoid, box_ellipsoid, yaw_matrix
from planners.ellipsoid.sources import EllipsoidSource
from planners.mpc.constraints import StepContext
from sh_gym.scenarios.types import Box

RNG = np.random.default_rng(3)
BOX = Box((2.0, 0.5, 1.0), (0.5, 0.3, 0.8), yaw=0.3)


def _context(x0=(0, 0, 1), prev=None, obstacles=(BOX,)):
    it = SimpleNamespace(obstacles=tuple(obstacles), agent_radius=0.2)
    x0 = np.r_[np.asarray(x0, float), np.zeros(3)]
    return StepContext(x0, np.zeros(3), np.zeros((0, 3)), np.zeros(0, bool), it, prev)


def _evaluate(factory, positions, context):
    """g (K, M) at numeric positions (M, 3) via the factory's own build()."""
    M = len(positions)
    P = ca.SX.sym("P", 3, M)
    th = ca.SX.sym("th", factory.n_parameters)
    block = factory.build(P, np.zeros(M), th)
    f = ca.Function("g", [P, th], [block.expr])
    g = np.asarray(f(positions.T, factory.numeric_parameters(context))).ravel()
    assert np.all(block.lb == 0) and np.all(np.isinf(block.ub))
    return g.reshape(factory.K, M)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=2, max_size=26),
    st.floats(1.0, 500.0),
)
def test_smooth_max_under_approximates_and_is_tight(z, alpha):
    z = np.array(z)
    s = smooth_max_margin(z, alpha)
    assert s <= z.max() + 1e-12
    assert z.max() - s <= np.log(len(z)) / alpha + 1e-12
    cas = float(ca.Function("f", [], [smooth_max_margin_casadi(ca.DM(z), alpha)])()["o0"])
    assert np.isclose(cas, s, atol=1e-12)


def test_smooth_max_is_stable_for_large_arguments():
    z = np.array([800.0, 790.0, -900.0])
    assert np.isclose(smooth_max_margin(z, 100.0), 800.0 - np.log(3) / 100, atol=1e-9)


def test_disjunctive_never_admits_a_point_inside_the_polytope_and_tends_to_the_max():
    src = EllipsoidSource(max_obstacles=2)
    e = box_ellipsoid(BOX.center, BOX.half_extents, BOX.yaw, 0.2, EllipsoidSource().inflation)
    pts = e.center + RNG.uniform(-3, 3, size=(4000, 3))
    gaps = []
    for alpha in (5.0, 20.0, 100.0, 1000.0):
        f = DisjunctiveConstraint(src, alpha=alpha)
        n, b = f.faces(e)
        zmax = ((pts - e.center) @ n.T - b).max(axis=1)
        g = _evaluate(f, pts, _context())
        inside = zmax < 0
        assert inside.sum() > 100 and (~inside).sum() > 100
        assert np.all(g[0, inside] < 0)  # never admits a point inside the polytope
        assert np.all(g[0] <= zmax + 1e-12)  # under-approximation everywhere
        assert np.all(g[1] == 1.0)  # the empty slot is harmless
        gaps.append(np.max(zmax - g[0]))
        assert gaps[-1] <= np.log(f.F) / alpha + 1e-12
    assert np.all(np.diff(gaps) < 0) and gaps[-1] < 3e-3  # approaches the max


def test_disjunctive_admits_only_points_outside_the_ellipsoid():
    f = DisjunctiveConstraint(EllipsoidSource(max_obstacles=1), alpha=50.0, face_set="all")
    e = box_ellipsoid(BOX.center, BOX.half_extents, BOX.yaw, 0.2, EllipsoidSource().inflation)
    pts = e.center + RNG.uniform(-3, 3, size=(4000, 3))
    g = _evaluate(f, pts, _context())[0]
    assert np.all(e.level(pts[g >= 0]) > 1.0)


def test_chance_tightening_offsets():
    sigma = np.diag([0.01, 0.04, 0.0])
    f0 = DisjunctiveConstraint(EllipsoidSource(), face_set="box")
    f1 = DisjunctiveConstraint(EllipsoidSource(), face_set="box", sigma=sigma, delta=0.05)
    assert np.isclose(f1.kappa, norm.ppf(0.95))
    e = Ellipsoid([0, 0, 0], yaw_matrix(0.0), [1.0, 1.0, 1.0])
    n, b0 = f0.faces(e)
    _, b1 = f1.faces(e)
    expected = f1.kappa * np.sqrt(np.einsum("fi,ij,fj->f", n, sigma, n))
    assert np.allclose(b1 - b0, expected) and np.all(b1 >= b0)


def test_ellipsoid_constraint_sign_matches_the_level_set():
    f = EllipsoidConstraint(EllipsoidSource(max_obstacles=3))
    e = box_ellipsoid(BOX.center, BOX.half_extents, BOX.yaw, 0.2, EllipsoidSource().inflation)
    pts = e.center + RNG.uniform(-2, 2, size=(2000, 3))
    g = _evaluate(f, pts, _context())
    assert np.allclose(g[0], e.level(pts) - 1.0)
    assert np.all(g[1:] == 1.0)


def test_tangent_half_spaces_are_safe_and_touch_at_the_linearisation_point():
    M = 16
    f = TangentConstraint(EllipsoidSource(max_obstacles=1), n_samples=M)
    e = box_ellipsoid(BOX.center, BOX.half_extents, BOX.yaw, 0.2, EllipsoidSource().inflation)
    pbar = e.center + RNG.normal(size=(M, 3)) * 3
    ctx = _context(prev=pbar)
    # every sample's half-space excludes the whole ellipsoid: put all samples on its surface
    u = RNG.normal(size=(3000, 3))
    surf = e.center + (u / np.linalg.norm(u, axis=1, keepdims=True) * e.semi_axes) @ e.rotation.T
    for q in surf[::10]:
        assert np.all(_evaluate(f, np.tile(q, (M, 1)), ctx) <= 1e-9)
    # the point where pbar's ray leaves the ellipsoid satisfies it with equality
    d = (pbar - e.center) / np.sqrt(e.level(pbar))[:, None]
    assert np.allclose(_evaluate(f, e.center + d, ctx)[0], 0.0, atol=1e-9)
    assert np.all(_evaluate(f, e.center + 2 * d, ctx)[0] > 0)
