"""Constrained least-squares fit: known answers, properties on random clouds, typed failures."""

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planners.sh import FitStatus, SHFreeSpace, fibonacci_sphere, radius_of_concern, real_sh
from planners.sh.synthetic import random_clutter, raycast

TOL = 1e-9


def _cloud(seed, n_dirs, n_spheres=6, n_boxes=3):
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    u = fibonacci_sphere(n_dirs) @ q
    clutter = random_clutter(rng, n_spheres=n_spheres, n_boxes=n_boxes, extent=3.5)
    return u, raycast(clutter, u, 8.0)


def test_radius_of_concern_default():
    assert radius_of_concern() == pytest.approx(4.2)
    assert SHFreeSpace().radius == pytest.approx(4.2)


def test_constant_sphere_fit():
    # Nothing in range: the region is the sphere b = R - r_agent, x0 = b sqrt(4 pi).
    est = SHFreeSpace(order=4, radius=3.0, agent_radius=0.5, angular_margin=False)
    u = fibonacci_sphere(400)
    reg = est.fit(u * 10.0)
    assert reg.status is FitStatus.OK
    expect = np.zeros(25)
    expect[0] = 2.5 * math.sqrt(4.0 * math.pi)
    np.testing.assert_allclose(reg.coefficients, expect, atol=1e-9)
    np.testing.assert_allclose(reg.radius(u), 2.5, atol=1e-9)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    n_dirs=st.integers(60, 800),
    solver=st.sampled_from(["daqp", "piqp"]),
    sphere_rows=st.booleans(),
)
def test_fit_properties_and_fast_equals_full(seed, n_dirs, solver, sphere_rows):
    u, t = _cloud(seed, n_dirs)
    fast = SHFreeSpace(solver=solver, erode_sphere_points=sphere_rows)
    full = SHFreeSpace(solver=solver, method="full", erode_sphere_points=sphere_rows)
    reg = fast.fit_directions(u, t)
    ref = full.fit_directions(u, t)
    assert reg.status is FitStatus.OK and ref.status is FitStatus.OK
    pre = fast.free_distances(u, t)
    r_meas = reg.radius(pre.directions)
    r_sph = reg.radius(fast.lsq.sphere_dirs)
    upper = fast.bound if pre.sphere_upper is None else pre.sphere_upper
    assert r_meas.min() >= -TOL and r_sph.min() >= -TOL
    assert np.max(r_meas - pre.free) <= TOL
    assert np.max(r_sph - upper) <= TOL and r_sph.max() <= fast.bound + TOL
    assert abs(reg.objective - ref.objective) <= 1e-9 * ref.objective
    # The reference obeys the same constraints (same tolerance).
    assert np.max(ref.radius(pre.directions) - pre.free) <= TOL


def test_warm_start_sequence_matches_full():
    # A drifting cloud: the warm start must not change the answer.
    fast, full = SHFreeSpace(), SHFreeSpace(method="full")
    u, t = _cloud(7, 1000)
    for k in range(4):
        tk = t * (1.0 + 0.02 * k)
        a, b = fast.fit_directions(u, tk), full.fit_directions(u, tk)
        assert abs(a.objective - b.objective) <= 1e-9 * b.objective


def test_infeasible_gives_stop_region():
    est = SHFreeSpace(agent_radius=0.3)
    u = fibonacci_sphere(600)
    t = np.full(600, 10.0)
    t[np.argmax(u[:, 0])] = 0.2  # a point 0.2 m ahead, inside the 0.3 m agent
    reg = est.fit_directions(u, t)
    assert reg.status is FitStatus.INFEASIBLE and not reg.ok and reg.n_infeasible >= 1
    np.testing.assert_array_equal(reg.coefficients, 0.0)  # "stop", never silently unsafe
    # A point just outside the agent radius is not an intrusion.
    t[np.argmax(u[:, 0])] = 0.31
    assert est.fit_directions(u, t).status is FitStatus.OK


def test_degenerate_inputs():
    est = SHFreeSpace()
    empty = est.fit(np.zeros((0, 3)))
    assert empty.status is FitStatus.DEGENERATE
    np.testing.assert_array_equal(empty.coefficients, 0.0)  # "stop"
    allnan = est.fit(np.full((50, 3), np.nan))
    assert allnan.status is FitStatus.DEGENERATE and np.all(allnan.coefficients == 0.0)
    u = fibonacci_sphere(300)
    t = np.full(300, 10.0)
    t[:5] = np.nan
    part = est.fit_directions(u, t)
    assert part.status is FitStatus.DEGENERATE and part.n_invalid == 5
    assert part.radius(u).max() > 1.0  # the valid rays still give a region


def test_region_api():
    u, t = _cloud(3, 800)
    est = SHFreeSpace()
    reg = est.fit_directions(u, t)
    dirs = fibonacci_sphere(50)
    r = reg.radius(dirs)
    inside, outside = dirs * (0.5 * r)[:, None], dirs * (r + 0.1)[:, None]
    assert reg.contains(inside).all() and not reg.contains(outside).any()
    np.testing.assert_allclose(reg.margin(inside), 0.5 * r, atol=1e-12)
    np.testing.assert_allclose(reg.margin(outside), -0.1, atol=1e-12)
    assert reg.contains(np.zeros((1, 3)))[0]
    x, y, z = reg.mesh(10, 20)
    assert x.shape == y.shape == z.shape == (10, 20)
    assert reg.coefficients.shape == (25,) and reg.order == 4
    sym = ca.MX.sym("u", 3)
    f = ca.Function("r", [sym], [reg.casadi_radius(sym)])
    np.testing.assert_allclose([float(f(d)) for d in dirs[:5]], r[:5], atol=1e-12)
    np.testing.assert_allclose(real_sh(4, dirs) @ reg.coefficients, r)


def test_config_validation():
    with pytest.raises(ValueError):
        SHFreeSpace(agent_radius=-1.0)
    with pytest.raises(ValueError):
        SHFreeSpace(radius=0.1, agent_radius=0.2)
    with pytest.raises(ValueError):
        SHFreeSpace(solver="cvxopt")
    with pytest.raises(ValueError):
        SHFreeSpace(n_sphere_points=10)
