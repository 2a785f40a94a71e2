"""The MPC core against known answers: exact discretisation and the LQR/Riccati solution."""

import numpy as np
import pytest
from scipy.linalg import expm

from planners.mpc.model import LinearModel, transition
from planners.mpc.problem import Formulation, InputBound, MPCConfig, build_problem
from planners.mpc.solvers import MPCSolver, SolverConfig, SolverKind

K, TAU = 1.0, 0.3


def test_transition_matches_matrix_exponential():
    k, tau, dt = 0.9, 0.25, 0.5
    # Continuous per axis: d/dt [p, v, u] = [[0, 1, 0], [0, -1/tau, k/tau], [0, 0, 0]] [p, v, u].
    M = np.array([[0.0, 1.0, 0.0], [0.0, -1.0 / tau, k / tau], [0.0, 0.0, 0.0]])
    E = expm(M * dt)
    A, B = transition(k, tau, dt)
    assert np.allclose(A[0, 0], E[0, 0]) and np.allclose(A[0, 3], E[0, 1])
    assert np.allclose(A[3, 3], E[1, 1]) and np.allclose(B[0, 0], E[0, 2])
    assert np.allclose(B[3, 0], E[1, 2]) and np.allclose(A[0, 1], 0.0)


def test_intermediate_samples_lie_on_the_continuous_trajectory():
    model = LinearModel.evenly_sampled(K, TAU, 0.5, 4)
    rng = np.random.default_rng(0)
    x0, us = rng.normal(size=6), rng.normal(size=(3, 3))
    pos = model.sample_positions(x0, us).reshape(3, 5, 3)
    # Step 1's second intermediate sample at t = 0.5 + 0.4 * 0.5 s.
    x1 = model.A @ x0 + model.B @ us[0]
    A, B = transition(K, TAU, 0.2)
    assert np.allclose(pos[1, 1], (A @ x1 + B @ us[1])[:3])
    assert np.allclose(model.sample_times(3)[:5], [0.1, 0.2, 0.3, 0.4, 0.5])


def riccati_inputs(A, B, Qx, R, Qf, e0, N):
    """Finite-horizon LQR: min sum_{t=1..N} e_t'Qx e_t + u_{t-1}'R u_{t-1} + e_N'Qf e_N."""
    S = Qx + Qf
    gains = []
    for _ in range(N):
        Kt = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
        gains.append(Kt)
        S = Qx + A.T @ S @ (A - B @ Kt)
    gains.reverse()
    e, us = e0.copy(), []
    for Kt in gains:
        u = -Kt @ e
        us.append(u)
        e = A @ e + B @ u
    return np.array(us)


@pytest.mark.parametrize(
    "kind,formulation",
    [
        (SolverKind.SQP, Formulation.CONDENSED),
        (SolverKind.IPOPT, Formulation.CONDENSED),
        (SolverKind.SQP, Formulation.MULTIPLE_SHOOTING),
    ],
)
def test_unconstrained_mpc_equals_riccati(kind, formulation):
    cfg = MPCConfig(
        horizon=2.0,
        steps=4,
        n_intermediate=2,
        position_weight=(1.0, 2.0, 0.5),
        input_weight=1.0,
        terminal_position_weight=3.0,
        terminal_velocity_weight=0.7,
        formulation=formulation,
    )
    model = LinearModel.evenly_sampled(K, TAU, cfg.dt, cfg.n_intermediate)
    # v_max far above what the optimum uses: the bounds are inactive, as with obstacles far away.
    problem = build_problem(model, cfg, [], v_max=1e3)
    solver = MPCSolver(problem, SolverConfig(kind=kind, fallback_ipopt=False))
    x0 = np.array([0.3, -0.2, 1.0, 0.5, 0.1, -0.3])
    goal = np.array([4.0, 1.5, 2.0])
    res = solver.solve(problem.parameters(x0, goal, []), np.zeros(problem.n_w))[0]
    assert res.success, res.status
    U = np.asarray(problem.inputs_of(res.w)).T
    Qx = np.zeros((6, 6))
    Qx[:3, :3] = np.diag(cfg.position_weight)
    Qf = np.zeros((6, 6))
    Qf[:3, :3] = np.diag(cfg.terminal_position_weight)
    Qf[3:, 3:] = np.diag(cfg.terminal_velocity_weight)
    e0 = x0 - np.concatenate([goal, np.zeros(3)])  # goal states are equilibria of the model
    U_lqr = riccati_inputs(model.A, model.B, Qx, np.diag(cfg.input_weight), Qf, e0, cfg.steps)
    assert np.max(np.abs(U - U_lqr)) < 1e-4


def test_input_bounds_box_and_norm_are_respected():
    for bound in InputBound:
        cfg = MPCConfig(input_bound=bound)
        model = LinearModel.evenly_sampled(K, TAU, cfg.dt, cfg.n_intermediate)
        problem = build_problem(model, cfg, [], v_max=2.0)
        res = MPCSolver(problem, SolverConfig()).solve(
            problem.parameters(np.zeros(6), [30.0, 30.0, 5.0], []), np.zeros(problem.n_w)
        )[-1]
        assert res.success, res.status
        U = np.asarray(problem.inputs_of(res.w)).T
        if bound is InputBound.BOX:
            assert np.max(np.abs(U)) <= 2.0 + 1e-6 and np.max(np.abs(U)) > 1.99
        else:
            assert np.max(np.linalg.norm(U, axis=1)) <= 2.0 + 1e-5
            assert np.max(np.linalg.norm(U, axis=1)) > 1.99


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="steps"):
        MPCConfig(steps=0)
    with pytest.raises(ValueError, match="input_weight"):
        MPCConfig(input_weight=-1.0)
    with pytest.raises(ValueError):
        MPCConfig(input_bound="l1")


@pytest.mark.parametrize("formulation", ["condensed", "multiple-shooting"])
def test_inputs_array_equals_the_casadi_inputs_of(formulation):
    from planners.mpc.constraints import BoundsConstraint

    cfg = MPCConfig(horizon=1.0, steps=4, n_intermediate=1, formulation=formulation)
    model = LinearModel.evenly_sampled(1.0, 0.4, cfg.dt, cfg.n_intermediate)
    pr = build_problem(model, cfg, [BoundsConstraint(0.05)], 2.0)
    w = np.random.default_rng(1).normal(size=pr.n_w)
    np.testing.assert_array_equal(pr.inputs_array(w), np.asarray(pr.inputs_of(w)).T)
    assert pr.inputs_array(w).shape == (4, 3)
