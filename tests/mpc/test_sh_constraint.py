"""The SH star-convex constraint: smooth at the centre, and why intermediate samples matter."""

import casadi as ca
import numpy as np
import pytest

from planners.mpc.model import LinearModel
from planners.mpc.problem import MPCConfig, build_problem
from planners.mpc.sh_constraint import SHConstraint, sh_radius_function
from planners.mpc.solvers import MPCSolver, SolverConfig
from planners.sh import fibonacci_sphere, real_sh

K, TAU = 1.0, 0.3


def two_lobe_coefficients(order: int = 8, width: float = 0.3, low: float = 0.2) -> np.ndarray:
    """A hand-built star-convex region: 3 m lobes along +x and +y, a notch (~0.2 m) between."""
    dirs = fibonacci_sphere(3000)
    ax = np.arccos(np.clip(dirs @ [1.0, 0, 0], -1, 1))
    ay = np.arccos(np.clip(dirs @ [0, 1.0, 0], -1, 1))
    r = low + (3.0 - low) * np.maximum(np.exp(-((ax / width) ** 2)), np.exp(-((ay / width) ** 2)))
    return np.linalg.lstsq(real_sh(order, dirs), r, rcond=None)[0]


def dense_margin(order, coeffs, x0, inputs, dt):
    """min over a 50-per-step resampling of r_SH(dir) - |p - p0| along the exact trajectory."""
    dense = LinearModel.evenly_sampled(K, TAU, dt, 49).sample_positions(x0, inputs) - x0[:3]
    n = np.linalg.norm(dense, axis=1)
    return float(np.min(real_sh(order, dense / n[:, None]) @ coeffs - n))


def test_margin_function_is_smooth_at_the_centre():
    f = sh_radius_function(4, 1e-3)
    c = np.zeros(25)
    c[0] = 2.0 * np.sqrt(np.pi) * 1.5  # sphere of radius 1.5 m
    d = ca.SX.sym("d", 3)
    jac = ca.Function("j", [d], [ca.jacobian(f(d, c)[0], d)])
    for x in ([0.0, 0.0, 0.0], [1e-9, 0, 0], [0.5, -0.2, 0.1]):
        assert np.all(np.isfinite(np.asarray(jac(x))))
    assert float(f([0.5, 0, 0], c)[0]) == pytest.approx(1.5 - np.sqrt(0.25 + 1e-6), abs=1e-9)


@pytest.mark.parametrize("kind", ["ipopt", "sqp"])
def test_knot_only_constraints_cut_the_notch_and_samples_prevent_it(kind):
    order = 8
    coeffs = two_lobe_coefficients(order)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0])  # moving along +y, goal along +x
    goal = np.array([5.0, 0.0, 0.0])
    theta = np.concatenate([coeffs, x0[:3]])
    plans, problems = {}, {}
    for n_int in (0, MPCConfig().n_intermediate):
        cfg = MPCConfig(n_intermediate=n_int, terminal="none")  # the samples' effect alone
        model = LinearModel.evenly_sampled(K, TAU, cfg.dt, n_int)
        pr = build_problem(model, cfg, [SHConstraint(order)], v_max=2.0)
        p = pr.parameters(x0, goal, [theta])
        res = MPCSolver(pr, SolverConfig(kind=kind)).solve(
            p, pr.initial_guess(x0, np.tile([0.2, 0.2, 0.0], (4, 1)))
        )
        best = next(a for a in res if a.success)
        plans[n_int] = np.asarray(pr.inputs_of(best.w)).T
        problems[n_int] = (pr, p, cfg.dt)
    knots_only, default = plans[0], plans[MPCConfig().n_intermediate]
    dt = problems[0][2]
    # The knot-only plan is feasible at its knots but its flight between them enters the notch.
    assert dense_margin(order, coeffs, x0, knots_only, dt) < -0.05
    # The default problem (with intermediate samples) rejects that plan ...
    pr, p, _ = problems[MPCConfig().n_intermediate]
    g = np.asarray(pr.check(pr.model.sample_positions(x0, knots_only).T, p)).ravel()
    assert np.min(g) < -0.05
    # ... and its own plan stays (up to the residual between samples) inside the region.
    assert dense_margin(order, coeffs, x0, default, dt) > -0.01
