"""The LP infeasibility screen of SFC-MPC's problem (planners.sfc.feasibility): sound and cheap.

Pure cores (no simulator): SFC-MPC's problem (the polytope factory, the braking segment, the
tilt cone) built from the paper's model; the truth is Ipopt solving the feasibility problem
(zero cost) with a large iteration budget from several starts.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planners.mpc.model import LinearModel
from planners.mpc.problem import InputBound, MPCConfig, build_problem
from planners.mpc.solvers import MPCSolver, SolverConfig
from planners.sfc.constraint import PolytopeConstraint
from planners.sfc.feasibility import LinearFeasibility
from planners.sfc.polytope import clip_normals
from sh_gym.contract import AccelerationLimits

K, TAU, V_MAX, TOL, FACES = 1.0, 0.42, 2.0, 1e-4, 16
LIMITS = AccelerationLimits(max_tilt=0.6, max_climb_accel=6.0, max_descent_accel=6.0)


def _problem(input_bound=InputBound.BOX):
    cfg = MPCConfig(input_bound=input_bound)
    model = LinearModel.evenly_sampled(K, TAU, cfg.dt, cfg.n_intermediate)
    poly = PolytopeConstraint(FACES, 0.05)
    return build_problem(model, cfg, [poly], V_MAX, limits=LIMITS), poly


def _params(problem, poly, A, b, x0, goal=(5.0, 0.0, 0.0)):
    Ap = np.zeros((poly.max_faces, 3))
    bp = np.full(poly.max_faces, 1e3)
    Ap[: len(A)], bp[: len(A)] = A, b
    theta = np.concatenate([Ap.reshape(-1), bp])
    return problem.parameters(np.asarray(x0, float), np.asarray(goal, float), [theta])


_TRUTH: dict = {}


def _truly_feasible(problem, p, starts) -> bool:
    """Ipopt on the feasibility problem (zero cost), 300 iterations, from each start: True if
    any run ends within TOL of every constraint."""
    if id(problem) not in _TRUTH:
        opts = {"ipopt": {"print_level": 0, "max_iter": 300, "sb": "yes"}, "print_time": False}
        s = ca.nlpsol("feas", "ipopt", {**problem.nlp, "f": 0}, opts)
        check = MPCSolver(problem, SolverConfig(fallback_ipopt=False, retry_cold=False))
        _TRUTH[id(problem)] = (problem, s, check)
    _, s, check = _TRUTH[id(problem)]
    for w0 in starts:
        r = s(x0=w0, p=p, lbx=problem.lbx, ubx=problem.ubx, lbg=problem.lbg, ubg=problem.ubg)
        if check._violation(np.asarray(r["x"]).ravel(), p) <= TOL:
            return True
    return False


PROBLEM = _problem()


def _box(half, center=(0.0, 0.0, 0.0)):
    """A cube (6 faces) of half-size `half` (m) around `center` as unit rows (A, b)."""
    A = np.vstack([np.eye(3), -np.eye(3)])
    return A, A @ np.asarray(center, float) + half


def test_braking_short_of_a_face_is_proved_infeasible_and_open_space_is_not():
    problem, poly = PROBLEM
    screen = LinearFeasibility(problem, TOL)
    assert screen.nonlinear.sum() == problem.config.steps + 1  # the tilt-cone rows only
    w0 = np.zeros(problem.n_w)
    # 2 m/s towards a face 0.15 m ahead (0.10 m inside the plan margin): no stop fits.
    A, b = _box(3.0, center=(-2.85, 0.0, 0.0))
    p = _params(problem, poly, A, b, [0, 0, 1.5, 2.0, 0, 0])
    assert screen.infeasible(p, w0)
    assert not _truly_feasible(problem, p, [w0, -np.ones(problem.n_w), np.ones(problem.n_w)])
    # the same speed with 3 m of room: feasible, and the screen says so
    A, b = _box(3.0)
    p = _params(problem, poly, A, b, [0, 0, 1.5, 2.0, 0, 0])
    assert not screen.infeasible(p, w0)


def test_never_infeasible_where_a_plan_exists_on_random_polytopes():
    """Soundness: wherever Ipopt finds a point within TOL, the screen must not say
    infeasible; and it decides most of the truly infeasible cases (it is not vacuous)."""
    rng = np.random.default_rng(0)
    problem, poly = PROBLEM
    screen = LinearFeasibility(problem, TOL)
    normals = clip_normals()
    n_inf = n_caught = n_feas = 0
    for _ in range(14):
        rows = normals[rng.choice(len(normals), size=10, replace=False)]
        tilt = rows + 0.3 * rng.normal(size=rows.shape)
        A = np.vstack([tilt / np.linalg.norm(tilt, axis=1, keepdims=True), np.eye(3), -np.eye(3)])
        b = rng.uniform(0.05, 1.0, size=len(A))  # the drone at the origin, inside
        b[-6:] = 4.0
        v = rng.uniform(-2.0, 2.0, size=3)
        p = _params(problem, poly, A, b, np.concatenate([np.zeros(3), v]))
        w0 = rng.uniform(-V_MAX, V_MAX, size=problem.n_w)
        starts = [w0, np.tile(-v, problem.config.steps)]
        feasible = _truly_feasible(problem, p, starts)
        said = screen.infeasible(p, w0)
        if feasible:
            n_feas += 1
            assert not said, "the screen called a feasible problem infeasible"
        else:
            n_inf += 1
            n_caught += said
    print(f"feasible {n_feas}, infeasible {n_inf}, proved {n_caught}")
    assert n_feas >= 3 and n_inf >= 3, (n_feas, n_inf)
    assert n_caught >= 0.8 * n_inf, (n_caught, n_inf)


def test_a_problem_with_a_convex_upper_bounded_row_is_refused():
    problem, _ = _problem(InputBound.NORM)  # |u|^2 <= v_max^2: the relaxation is not sound
    with pytest.raises(ValueError, match="nonlinear constraint rows"):
        LinearFeasibility(problem, TOL)
    with pytest.raises(ValueError, match="rounds"):
        LinearFeasibility(_problem()[0], TOL, rounds=0)


def test_solver_chain_stops_at_the_screen_and_keeps_going_without_a_proof():
    problem, poly = PROBLEM
    solver = MPCSolver(problem, SolverConfig())
    screen = LinearFeasibility(problem, TOL)
    solver.screen = screen.infeasible
    w0 = np.zeros(problem.n_w)
    A, b = _box(3.0, center=(-2.85, 0.0, 0.0))
    p = _params(problem, poly, A, b, [0, 0, 1.5, 2.0, 0, 0])
    attempts = solver.solve(p, w0)
    assert [a.solver for a in attempts] == ["sqp-qpoases", "screen"]
    assert not any(a.success for a in attempts) and attempts[-1].status == "infeasible"
    A, b = _box(3.0)
    p = _params(problem, poly, A, b, [0, 0, 1.5, 2.0, 0, 0])
    attempts = solver.solve(p, w0)
    assert attempts[0].success and len(attempts) == 1
