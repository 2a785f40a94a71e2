"""SH-MPC's moving-obstacle margins (obstacle_speed > 0): more erosion, a radial margin that
grows along the plan, and an escape that outruns such an obstacle, so a drone backs away from
a wall closing in on it, which the static-world planner (the paper's, obstacle_speed=0) lets
hit it."""

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from planners.config import build_config
from planners.mpc.model import transition
from planners.mpc.sh_constraint import SHConstraint
from planners.sh_mpc import SHMPCConfig, SHMPCPlanner
from tests.mpc.test_planner import interface, observation, wall_ranges

START = np.array([0.0, 0.0, 1.0])
BODY = 0.2  # the test interface's agent radius (m)


def test_margins_follow_the_config():
    cfg = build_config(
        SHMPCConfig, {"moving": {"speed": 0.8, "lead_time": 0.25, "growth_horizon": 0.5}}
    )
    assert cfg.moving.margin == pytest.approx(0.2)
    static, aware = SHMPCPlanner(interface()), SHMPCPlanner(interface(), cfg)
    assert aware.free_space.agent_radius == pytest.approx(static.free_space.agent_radius + 0.2)
    assert aware.sh_constraint.growth == 0.8 and static.sh_constraint.growth == 0.0


def test_radial_margin_grows_with_sample_time_up_to_the_horizon():
    con = SHConstraint(2, shrink=0.05, growth=0.8, growth_horizon=0.5)
    times = np.array([0.0, 0.1, 0.25, 0.5, 1.0, 2.0])
    params = ca.SX.sym("p", con.n_parameters)
    block = con.build(ca.SX.sym("pos", 3, len(times)), times, params)
    np.testing.assert_allclose(block.lb, [0.05, 0.13, 0.25, 0.45, 0.45, 0.45])
    with pytest.raises(ValueError, match="growth"):
        SHConstraint(2, growth=-1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"moving.speed": -0.1}, "moving.speed"),
        ({"moving.lead_time": np.nan}, "lead_time"),
        ({"moving.growth_horizon": -1.0}, "growth_horizon"),
    ],
)
def test_bad_obstacle_speed_settings_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        build_config(SHMPCConfig, kwargs)


def hover_as_a_wall_closes_in(planner, wall_speed: float, steps: int = 60, x_wall0: float = 1.5):
    """Hold START (the goal) while the plane x = x_wall moves towards -x at wall_speed (m/s);
    closed loop on the exact closed-loop model. Returns the centre-to-wall gap per step (m)."""
    it = planner.interface
    A, B = transition(it.closed_loop.k, it.closed_loop.tau, it.decision_dt)
    x = np.concatenate([START, np.zeros(3)])
    gaps = []
    for i in range(steps):
        x_wall = x_wall0 - wall_speed * it.decision_dt * i
        gaps.append(x_wall - x[0])
        obs = observation(x[:3], x[3:], START, wall_ranges(x[:3], x_wall))
        action, _ = planner.predict(obs)
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
        x = A @ x + B @ (action[:3] * it.action_scaling.v_max)
    return np.array(gaps)


def test_static_planner_is_caught_by_a_closing_wall_the_speed_margin_is_not():
    wall_speed = 0.6
    # both without tracks (the default's): the static world against the speed margin alone
    no_tracks = {"tracks.enabled": False}
    static = hover_as_a_wall_closes_in(
        SHMPCPlanner(interface(), build_config(SHMPCConfig, no_tracks)), wall_speed
    )
    aware = hover_as_a_wall_closes_in(
        SHMPCPlanner(interface(), build_config(SHMPCConfig, {**no_tracks, "moving.speed": 0.8})),
        wall_speed,
    )
    assert static.min() < BODY  # waits for the wall, then escapes at 0.3 m/s: too slow
    assert aware.min() > BODY + 0.05  # backs away in time, and keeps clear


def test_registered_moving_variant():
    import planners

    env = SimpleNamespace(unwrapped=SimpleNamespace(planner_interface=interface))
    moving = planners.make("sh-mpc-moving", env)
    assert moving.config.moving.speed == 0.8 and moving.sh_constraint.growth == 0.8
    assert moving.track_part is None  # an ablation: the margins without the tracks
    assert planners.make("sh-mpc-moving", env, **{"moving.speed": 0.5}).config.moving.speed == 0.5
    assert planners.make("sh-mpc", env).config.moving.speed == 0.0
