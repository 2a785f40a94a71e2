"""Plans that end at rest, the acceleration envelope, the fallback's choice, the monitor (issue 15).

Pure cores, no simulator: the braking segment keeps the rest point inside the constraint
where the paper's MPC (no terminal condition) plans to leave at speed; the acceleration
constraint keeps a full-speed reversal inside the tilt cone; the fallback flies the last
plan while its re-checked continuation fits and brakes otherwise.
"""

from __future__ import annotations

import numpy as np
import pytest

from planners.mpc import acceleration
from planners.mpc.constraints import BallConstraint
from planners.mpc.fallback import Fallback, Plan, choose, continuation
from planners.mpc.model import LinearModel
from planners.mpc.problem import MPCConfig, TerminalCondition, build_problem
from planners.mpc.solvers import MPCSolver, SolverConfig, SolverKind
from sh_gym.contract import AccelerationLimits

K, TAU = 1.0, 0.42
LIMITS = AccelerationLimits(max_tilt=0.6, max_climb_accel=6.0, max_descent_accel=6.0)
BALL_R = 3.0


def _problem(terminal, accel_scale=None, limits=None):
    cfg = MPCConfig(terminal=terminal, accel_scale=accel_scale)
    model = LinearModel.evenly_sampled(K, TAU, cfg.dt, cfg.n_intermediate)
    ball = BallConstraint(lambda ctx: (np.zeros(3), BALL_R))
    return build_problem(model, cfg, [ball], v_max=2.0, limits=limits), cfg


def _solve(problem, x0, goal):
    p = problem.parameters(x0, goal, [np.array([0.0, 0.0, 0.0, BALL_R])])
    solver = MPCSolver(problem, SolverConfig(kind=SolverKind.IPOPT, fallback_ipopt=False))
    res = solver.solve(p, problem.initial_guess(x0, np.tile([1.0, 0, 0], (4, 1))))[0]
    assert res.success, res.status
    return np.asarray(problem.inputs_of(res.w)).T, p


@pytest.mark.parametrize("terminal", list(TerminalCondition))
def test_plan_rest_point_inside_only_with_a_terminal_condition(terminal):
    # flying at 2 m/s toward the ball's edge, the goal far beyond it
    problem, cfg = _problem(terminal)
    x0 = np.array([1.0, 0, 0, 2.0, 0, 0])
    U, _ = _solve(problem, x0, np.array([20.0, 0, 0]))
    xN = problem.model.rollout(x0, U)[-1]
    rest = xN[:3] + TAU * xN[3:]  # where input 0 after the horizon brings the model to rest
    if terminal is TerminalCondition.NONE:
        assert np.linalg.norm(rest) > BALL_R + 0.01  # it counts on space it never checked
    else:
        assert np.linalg.norm(rest) <= BALL_R + 1e-3
        samples = problem.sample_positions(x0, U)
        assert samples.shape == (cfg.n_samples, 3)
        assert np.max(np.linalg.norm(samples, axis=1)) <= BALL_R + 1e-3
    if terminal is TerminalCondition.REST:
        assert np.max(np.abs(xN[3:])) < 1e-4


def test_full_speed_reversal_stays_inside_the_tilt_cone():
    x0 = np.array([0.0, 0, 0, 2.0, 2.0, 0])  # diagonal at 2.8 m/s, goal behind
    goal = np.array([-2.5, -2.5, 0.0])
    free, _ = _problem(TerminalCondition.BRAKE)
    capped, _ = _problem(TerminalCondition.BRAKE, acceleration.DEFAULT_SCALE, LIMITS)
    U_free, _ = _solve(free, x0, goal)
    U_cap, _ = _solve(capped, x0, goal)

    def accels(problem, U):
        xs = problem.model.rollout(x0, U)
        a = [acceleration.model_acceleration(U[t], xs[t, 3:], K, TAU) for t in range(len(U))]
        return np.array(a + [-xs[-1, 3:] / TAU])  # and the braking segment's start

    assert not LIMITS.contains(accels(free, U_free)[0])  # the box bound allows a reversal
    a = accels(capped, U_cap)
    assert np.all(LIMITS.contains(a, acceleration.DEFAULT_SCALE + 1e-6))


def test_limit_command_scales_into_the_cone():
    v = np.array([2.0, 2.0, 0.0])
    u = acceleration.limit_command(np.array([-2.0, -2.0, 0.0]), v, K, TAU, LIMITS, 0.85)
    a = acceleration.model_acceleration(u, v, K, TAU)
    assert LIMITS.contains(a, 0.85 + 1e-9)
    assert np.hypot(a[0], a[1]) == pytest.approx(0.85 * 9.81 * np.tan(0.6), rel=1e-6)
    inside = np.array([1.8, 2.0, 0.0])
    assert np.array_equal(acceleration.limit_command(inside, v, K, TAU, LIMITS), inside)


def test_fallback_flies_the_plan_while_it_fits_then_brakes_checked():
    problem, _ = _problem(TerminalCondition.BRAKE)
    x0 = np.array([0.0, 0, 0, 1.0, 0, 0])
    U, p = _solve(problem, x0, np.array([20.0, 0, 0]))
    plan = Plan(U, problem.config.dt, 0.0, p)
    # 0.1 s later, on the predicted state: the plan's continuation still fits its region
    x1 = problem.model.rollout(x0, U[:1])[0]
    choice = choose(plan, problem, x1, 0.0, None, tol=1e-6)
    assert choice.fallback == Fallback.PLAN_TAIL.value and choice.checked == "planning"
    assert np.array_equal(choice.command, U[0])
    # the newest region is a smaller ball that the plan leaves but braking now does not
    small = problem.parameters(x0, np.zeros(3), [np.array([0.0, 0.0, 0.0, 1.0])])
    choice = choose(plan, problem, x0, 0.0, small, tol=1e-6)
    assert choice.fallback == Fallback.PLAN_TAIL.value and choice.checked == "planning"
    # a drone far off its plan, outside both: braking is checked where it fits, else "none"
    off = np.array([2.9, 0, 0, 1.5, 0, 0])
    choice = choose(plan, problem, off, 0.0, small, tol=1e-6)
    assert choice.fallback == Fallback.STOP.value and choice.checked == "none"
    assert np.array_equal(choice.command, np.zeros(3))
    slow = np.array([0.5, 0, 0, 0.2, 0, 0])
    pos = continuation(Plan(np.zeros((4, 3)), 0.5, 0.0), problem, slow, 0.0)
    assert np.max(np.linalg.norm(pos, axis=1)) < 1.0  # braking from 0.2 m/s: 8 cm
    choice = choose(None, problem, slow, 0.0, small, tol=1e-6)
    assert choice.fallback == Fallback.STOP.value and choice.checked == "newest"


def test_a_fresh_factory_is_checked_as_of_now_not_as_planned():
    problem, _ = _problem(TerminalCondition.BRAKE)
    x0 = np.array([0.0, 0, 0, 1.0, 0, 0])
    U, p = _solve(problem, x0, np.array([20.0, 0, 0]))
    plan = Plan(U, problem.config.dt, 0.0, p)
    small = problem.parameters(x0, np.zeros(3), [np.array([0.0, 0.0, 0.0, 1.0])])
    static = choose(plan, problem, x0, 0.0, small, tol=1e-6)
    assert static.fallback == Fallback.PLAN_TAIL.value and static.checked == "planning"
    # the ball stands for something that moves: its block in the planning check is this
    # step's (the small ball), so the plan's own region no longer vouches for its tail,
    # and braking now, which fits the newest ball, is chosen instead
    moving = choose(plan, problem, x0, 0.0, small, tol=1e-6, fresh=("ball",))
    assert moving.fallback == Fallback.STOP.value and moving.checked == "newest"
    # a fresh block that is not there (no newest parameters): nothing old vouches either
    none = choose(plan, problem, x0, 0.0, None, tol=1e-6, fresh=("ball",))
    assert none.checked == "none"
    # a name no factory has changes nothing
    other = choose(plan, problem, x0, 0.0, small, tol=1e-6, fresh=("tracks",))
    assert other.checked == "planning"


def test_region_margin_of_a_sphere_region():
    from planners.mpc.monitor import region_margin
    from planners.mpc.sh_constraint import SHConstraint

    c = np.zeros(25)
    c[0] = 2.0 * np.sqrt(np.pi) * 1.5  # a sphere of 1.5 m
    sh = SHConstraint(4)
    theta = np.concatenate([c, [1.0, 2.0, 3.0]])
    sl = [slice(0, 28)]
    assert region_margin([sh], sl, theta, np.array([1.0, 2.5, 3.0])) == pytest.approx(1.0)
    assert region_margin([sh], sl, theta, np.array([1.0, 2.0, 5.0])) == pytest.approx(-0.5)
    assert region_margin([sh], sl, theta, np.array([1.0, 2.0, 3.0])) == pytest.approx(1.5)
    assert (
        region_margin([BallConstraint(lambda ctx: None)], [slice(0, 4)], theta, np.zeros(3)) is None
    )


def test_config_rejects_bad_terminal_and_scale():
    with pytest.raises(ValueError, match="terminal"):
        MPCConfig(terminal="soft")
    with pytest.raises(ValueError, match="accel_scale"):
        MPCConfig(accel_scale=1.5)
    with pytest.raises(ValueError, match="brake_samples"):
        MPCConfig(brake_samples=0)
