"""Solvers on prepared buffers and the fused plan check give the dict path's numbers."""

import gymnasium as gym
import numpy as np
import pytest

import planners
import sh_gym  # noqa: F401
from planners.mpc.prepared import PreparedCall, plan_check_function
from planners.mpc.solvers import MPCSolver, SolverConfig
from tests.mpc.test_compiled import small_problem


def _cases(pr, n=12, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x0 = np.concatenate([rng.uniform([-0.5, -0.5, 0.5], [0.5, 0.5, 1.5]), rng.normal(size=3)])
        goal = rng.uniform([-4, -4, 0.2], [4, 4, 3.0])
        p = pr.parameters(x0, goal, [np.array([-1, -1, 0, 0.6, 3, 3.0])])
        out.append((p, pr.initial_guess(x0, np.full((pr.config.steps, 3), 0.1))))
    return out


def test_prepared_solver_gives_the_dict_calls_numbers():
    pr = small_problem()
    a = MPCSolver(pr, SolverConfig(compiled="off", prepared_calls=False))
    b = MPCSolver(pr, SolverConfig(compiled="off", prepared_calls=True))
    lam = (None, None)
    n_ok = 0
    for p, w0 in _cases(pr):  # warm-started in sequence: qpOASES hot-starts in both
        ra, rb = a.solve(p, w0, *lam)[0], b.solve(p, w0, *lam)[0]
        np.testing.assert_array_equal(ra.w, rb.w)
        np.testing.assert_array_equal(ra.lam_g, rb.lam_g)
        assert (ra.status, ra.success, ra.iterations) == (rb.status, rb.success, rb.iterations)
        assert ra.violation == rb.violation
        assert ra.positions is None and rb.positions is not None
        np.testing.assert_array_equal(rb.positions, np.asarray(pr.positions_of(rb.w, p)).T)
        n_ok += ra.success
        lam = (ra.lam_x, ra.lam_g)
    assert n_ok >= 10


def test_plan_check_is_the_violation_and_the_positions():
    pr = small_problem()
    s = MPCSolver(pr, SolverConfig(compiled="off", prepared_calls=False))
    check = PreparedCall(plan_check_function(pr))
    rng = np.random.default_rng(1)
    for p, _ in _cases(pr):
        w = rng.uniform(-3.0, 3.0, pr.n_w)  # infeasible points too: |u| > v_max = 2
        viol, n_finite, pos = (np.array(r) for r in check(w, p))
        assert viol[0] == s._violation(w, p) and n_finite[0] == pr.n_w + pr.lbg.size
        np.testing.assert_array_equal(pos.reshape(-1, 3), np.asarray(pr.positions_of(w, p)).T)
    assert max(s._violation(rng.uniform(-3, 3, pr.n_w), p) for _ in range(20)) > 0.5
    b = MPCSolver(pr, SolverConfig(compiled="off", prepared_calls=True))
    w = rng.uniform(-1.0, 1.0, pr.n_w)
    p_inf = p.copy()
    p_inf[-1] = np.inf  # an infinite bound parameter: g is not finite
    for ww, pp in ((np.where(np.arange(pr.n_w) == 2, np.nan, w), p), (w, p_inf)):
        assert b._fused_check(ww, pp) == (np.inf, None)
        assert s._violation(ww, pp) == np.inf


def test_prepared_call_needs_dense_arguments():
    import casadi as ca

    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.SX(2, 1)])  # a structurally zero (sparse) output
    with pytest.raises(ValueError, match="dense"):
        PreparedCall(f)


def test_sh_mpc_sends_the_same_commands_with_prepared_calls():
    """The simulator as the plant; the new path flies, the old one sees the same scans."""
    env = gym.make("ShGym/NarrowGap-v1")
    obs, _ = env.reset(seed=3)
    new = planners.make("sh-mpc", env, **{"solver.compiled": "off"})
    old = planners.make("sh-mpc", env, **{"solver.compiled": "off", "solver.prepared_calls": False})
    for _ in range(25):
        a_new, _ = new.predict(obs)
        a_old, _ = old.predict(obs)
        np.testing.assert_array_equal(a_new, a_old)
        np.testing.assert_array_equal(new.last_record.plan, old.last_record.plan)
        obs, _, terminated, truncated, _ = env.step(a_new)
        if terminated or truncated:
            break
    assert sum(r.fallback == "none" for r in new.records) >= 20
    env.close()


def test_prepared_call_raises_where_the_evaluation_fails():
    import casadi as ca

    x = ca.SX.sym("x")
    nlp = {"x": x, "f": x**2, "g": x}
    opts = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}}
    solver = ca.nlpsol("s", "ipopt", nlp, opts)
    call = PreparedCall(solver)
    out = call(1.0, None, -1.0, 1.0, 0.5, 2.0, None, None)  # x in [0.5, 1]: x* = 0.5
    assert out[0][0] == pytest.approx(0.5, abs=1e-6) and call.stats()["success"]
    with pytest.raises(RuntimeError):  # lbg > ubg: CasADi refuses the problem
        call(1.0, None, -1.0, 1.0, 2.0, 1.0, None, None)
