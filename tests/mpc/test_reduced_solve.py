"""Steps whose moving-track constraint is vacuous solve the problem built without it
(`SolverConfig.drop_vacuous`): the same plan as the full problem, fewer QP rows."""

from types import SimpleNamespace

import numpy as np
import pytest

from planners.mpc.constraints import BallConstraint
from planners.mpc.model import LinearModel
from planners.mpc.problem import MPCConfig, build_problem
from planners.mpc.solvers import MPCSolver, SolverConfig
from planners.mpc.track_constraint import TrackConstraint
from planners.perception.tracks import Track, TrackSet


def _track(c, v):
    cov = np.diag([0.01] * 3 + [0.04] * 3)
    return Track(
        0, np.array(c, float), np.array([0.4, 0.4, 2.0]), np.array(v, float), cov, 5, 0, True
    )


def _setup(config=None):
    cfg = MPCConfig()
    model = LinearModel.evenly_sampled(1.0, 0.3, cfg.dt, cfg.n_intermediate)
    ball = BallConstraint(lambda ctx: (np.zeros(3), 4.0))
    tracks = TrackConstraint(3, 0.2)
    full = build_problem(model, cfg, [ball, tracks], 2.0)
    reduced = build_problem(model, cfg, [ball], 2.0)
    solver = MPCSolver(full, config or SolverConfig(compiled="off"))
    solver.attach_reduced(reduced, *full.kept_indices([1]))
    return full, reduced, solver, ball, tracks


def _params(full, ball, tracks, track_list):
    x0 = np.array([0.0, 0.0, 1.0, 0.8, 0.0, 0.0])
    ctx = SimpleNamespace(parts={"tracks": TrackSet(tuple(track_list), 0.0)}, x0=x0)
    thetas = [ball.numeric_parameters(ctx), tracks.numeric_parameters(ctx)]
    return full.parameters(x0, np.array([3.0, 0.5, 1.0]), thetas), thetas


def test_kept_indices_match_the_problem_built_without_the_factory():
    full, reduced, _, _, tracks = _setup()
    keep_p, keep_g = full.kept_indices([1])
    assert keep_p.size == reduced.n_p and keep_g.size == reduced.lbg.size
    assert full.lbg.size - keep_g.size == tracks.slots * full.config.n_samples
    np.testing.assert_array_equal(full.lbg[keep_g], reduced.lbg)
    np.testing.assert_array_equal(full.ubg[keep_g], reduced.ubg)
    assert set(full.row_factory[np.setdiff1d(np.arange(full.lbg.size), keep_g)]) == {1}


def test_a_vacuous_step_solved_reduced_gives_the_full_problems_plan():
    full, _, solver, ball, tracks = _setup()
    p, thetas = _params(full, ball, tracks, [])
    assert tracks.vacuous(thetas[1])
    w0 = np.tile([0.2, 0.0, 0.0], full.config.steps)
    a_full = solver.solve(p, w0)[0]
    a_red = solver.solve(p, w0, reduced=True)[0]
    assert a_full.success and a_red.success
    np.testing.assert_allclose(a_red.w, a_full.w, atol=1e-9)
    # duals lifted to the full rows, 0 on the dropped ones; they warm-start either solver
    _, keep_g = full.kept_indices([1])
    dropped = np.setdiff1d(np.arange(full.lbg.size), keep_g)
    assert a_red.lam_g.shape == (full.lbg.size,) and np.all(a_red.lam_g[dropped] == 0.0)
    again = solver.solve(p, a_red.w, a_red.lam_x, a_red.lam_g)[0]
    np.testing.assert_allclose(again.w, a_full.w, atol=1e-8)
    # the plan checks on the full problem too
    assert solver._violation(a_red.w, p) <= 1e-9


def test_a_moving_track_is_never_vacuous_and_its_rows_bind():
    full, _, solver, ball, tracks = _setup()
    # a track on the straight path to the goal: the full plan must bend round it
    p, thetas = _params(full, ball, tracks, [_track([1.5, 0.3, 1.0], [0.0, 0.0, 0.0])])
    assert not tracks.vacuous(thetas[1])
    w0 = np.tile([0.2, 0.0, 0.0], full.config.steps)
    a_full = solver.solve(p, w0)[0]
    assert a_full.success and solver._violation(a_full.w, p) <= 1e-4
    # a reduced solve ignores the track's rows; its plan is checked on the full problem, so
    # a wrong claim of vacuity cannot pass: the reduced attempt fails there and Ipopt
    # solves the full problem
    attempts = solver.solve(p, w0, reduced=True)
    assert not attempts[0].success and attempts[0].violation > 1e-3
    assert attempts[-1].solver == "ipopt" and attempts[-1].success


def test_attach_reduced_rejects_maps_of_the_wrong_size():
    full, reduced, solver, _, _ = _setup()
    keep_p, keep_g = full.kept_indices([1])
    with pytest.raises(ValueError, match="rows"):
        solver.attach_reduced(reduced, keep_p, keep_g[:-1])


def test_planner_solves_reduced_only_while_no_moving_track_is_held():
    gym = pytest.importorskip("gymnasium")
    import planners
    import sh_gym  # noqa: F401

    seen = {}
    for drop in (True, False):
        env = gym.make("ShGym/Dynamic-v1")
        obs, _ = env.reset(seed=0)
        pl = planners.make("sh-mpc", env, **{"solver.drop_vacuous": drop})
        pl.reset()
        flags, moving, actions = [], [], []
        for _ in range(40):
            a, _ = pl.predict(obs)
            ctx = pl.last_percept
            flags.append(pl.last_record.info.get("solve_reduced"))  # None: no solve
            moving.append(bool(ctx.parts["tracks"].moving()))
            actions.append(a)
            obs = env.step(a)[0]
        env.close()
        seen[drop] = (np.array(flags), np.array(moving), np.array(actions))
    flags, moving, _ = seen[True]
    solved = np.array([f is not None for f in flags])
    flags = np.array([bool(f) for f in flags])
    assert solved.sum() >= 30
    # reduced exactly when nothing moves
    np.testing.assert_array_equal(flags[solved], ~moving[solved])
    assert flags.any() and (solved & ~flags).any()  # Dynamic seed 0 has both kinds of steps
    assert all(f is None for f in seen[False][0])  # no reduced solver, nothing recorded
