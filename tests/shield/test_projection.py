"""The shield's QP on a known region, without a simulator (milliseconds).

A spherical region of radius rho (c_00 = 2 sqrt(pi) rho) around a drone at rest: the
command u held for h then braked comes to rest at exactly k h u (the closed-loop model,
`planners.mpc.model`), so the largest admissible speed along any direction is known in
closed form, and the projection of a too-fast command must land on it.
"""

import numpy as np
import pytest

from planners.mpc.constraints import BoundsConstraint
from planners.mpc.model import LinearModel
from planners.mpc.problem import MPCConfig, TerminalCondition, build_problem
from planners.mpc.sh_constraint import SHConstraint
from planners.sh import n_coefficients
from planners.shield import CommandProjection

K, TAU, HOLD, V_MAX = 1.0075, 0.4233, 0.1, 2.0
ORDER, SHRINK, EPS = 4, 0.05, 1e-3


def _projection(terminal=TerminalCondition.BRAKE, brake_samples=4):
    cfg = MPCConfig(
        horizon=HOLD,
        steps=1,
        n_intermediate=3,
        terminal=terminal,
        brake_samples=brake_samples,
        accel_scale=None,
    )
    model = LinearModel.evenly_sampled(K, TAU, HOLD, 3)
    sh = SHConstraint(ORDER, eps=EPS, shrink=SHRINK)
    return CommandProjection(build_problem(model, cfg, [sh], V_MAX))


def _params(rho, x0=None):
    x0 = np.zeros(6) if x0 is None else x0
    c = np.zeros(n_coefficients(ORDER))
    c[0] = 2.0 * np.sqrt(np.pi) * rho
    return np.concatenate([x0, np.zeros(3), c, x0[:3]])


def _u_star(rho):
    """The largest admissible speed from rest: the rest point k h u on the shrunk sphere."""
    return np.sqrt((rho - SHRINK) ** 2 - EPS**2) / (K * HOLD)


def test_a_command_inside_the_region_passes_unchanged():
    proj = _projection()
    p = _params(rho=0.2)
    u_ref = np.array([0.3, -0.4, 0.2])  # rest point at 0.055 m: well inside 0.15 m
    out = proj.project(u_ref, p)
    assert out.status == "pass" and out.iterations == 0
    np.testing.assert_array_equal(out.u, u_ref)


@pytest.mark.parametrize("direction", [[1.0, 0, 0], [0, -1.0, 0], [0.6, 0.0, 0.8]])
def test_a_too_fast_command_is_projected_onto_the_largest_admissible_speed(direction):
    proj = _projection()
    rho = 0.15
    p = _params(rho)
    d = np.asarray(direction) / np.linalg.norm(direction)
    out = proj.project(2.0 * d, p)  # full speed at the sphere
    assert out.success and out.status in ("projected", "max-iterations+line-search")
    assert proj.violation(out.u, p) == 0.0
    # the same direction (the nearest point of a ball-shaped set), at the known speed
    speed = np.linalg.norm(out.u)
    np.testing.assert_allclose(out.u / speed, d, atol=1e-6)
    # within the QP's backoff (1e-3 m at the rest point = 0.01 m/s) below the optimum
    assert _u_star(rho) - 0.011 <= speed <= _u_star(rho) + 1e-9


def test_without_the_braking_segment_the_same_command_passes():
    # only the hold is checked: the rest point k h u = 0.2 m lies outside the region
    proj = _projection(TerminalCondition.NONE)
    p = _params(rho=0.15)
    out = proj.project(np.array([2.0, 0, 0]), p)
    assert out.status == "pass"
    assert K * HOLD * 2.0 > 0.15 - SHRINK  # the unchecked rest point is outside


def test_an_empty_region_has_no_admissible_command():
    proj = _projection()
    x0 = np.array([0, 0, 0, 1.5, 0, 0])  # at speed, in a region of radius 0
    out = proj.project(np.zeros(3), _params(0.0, x0))
    assert not out.success and out.u is None and out.violation > 0


def test_a_nonfinite_command_is_not_projected():
    out = _projection().project(np.array([np.nan, 0, 0]), _params(0.5))
    assert not out.success and out.status == "nonfinite"


def test_the_problem_must_have_one_step():
    cfg = MPCConfig(horizon=0.4, steps=2, n_intermediate=0, accel_scale=None)
    model = LinearModel.evenly_sampled(K, TAU, 0.2, 0)
    problem = build_problem(model, cfg, [SHConstraint(ORDER)], V_MAX)
    with pytest.raises(ValueError, match="one condensed step"):
        CommandProjection(problem)


def _bounds_projection(relax):
    cfg = MPCConfig(horizon=HOLD, steps=1, n_intermediate=3, accel_scale=None)
    model = LinearModel.evenly_sampled(K, TAU, HOLD, 3)
    problem = build_problem(model, cfg, [BoundsConstraint()], V_MAX)
    return CommandProjection(problem, relax=relax)


def test_a_drone_that_drifted_into_the_margin_may_fly_back_but_not_further_out():
    # at rest 2 cm beyond the (already shrunk) box's y >= 0 side: braking violates by 2 cm
    x0 = np.array([0.0, -0.02, 1.0, 0, 0, 0])
    box = np.array([-10.0, 0.0, 0.0, 10.0, 10.0, 10.0])
    p = np.concatenate([x0, np.zeros(3), box])
    strict, relaxed = _bounds_projection(0.0), _bounds_projection(0.04)
    back, out = np.array([1.0, 0.5, 0]), np.array([1.0, -0.5, 0])
    assert not strict.project(back, p).success  # every command violates: fallback
    ok = relaxed.project(back, p)
    assert ok.status == "pass+relaxed"
    np.testing.assert_array_equal(ok.u, back)
    cut = relaxed.project(out, p)  # further out than braking: cut to no worse
    assert cut.success and cut.status.endswith("+relaxed")
    assert -1e-3 <= cut.u[1] <= 1e-9 and abs(cut.u[0] - 1.0) < 1e-6
    # 5 cm in (beyond relax = 4 cm): no relaxation, the fallback decides
    p_far = p.copy()
    p_far[1] = -0.05
    assert not relaxed.project(back, p_far).success
