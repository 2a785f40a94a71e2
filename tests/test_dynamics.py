"""Airframe, motor model and controller: hover drift, velocity-step tracking, identified model."""

import math

import numpy as np
import pytest

from sh_gym.contract import POS, QUAT, VEL, ClosedLoopModel
from sh_gym.identify import (
    IDENTIFIED,
    first_order_step,
    fit_first_order,
    record_step,
    relative_rms_error,
)
from sh_gym.scenarios.types import ScenarioSpec
from sh_gym.sim.controller import ControllerGains, RateController
from sh_gym.sim.quadrotor import GRAVITY, MotorModel, QuadrotorParams


def empty_env(**kwargs):
    from sh_gym.envs import DroneNavEnv

    spec = ScenarioSpec(
        name="empty",
        start_position=(0.0, 0.0, 5.0),
        goal_position=(90.0, 90.0, 90.0),
        bounds_min=(-100.0, -100.0, 0.0),
        bounds_max=(100.0, 100.0, 100.0),
        time_limit=60.0,
    )
    return DroneNavEnv(scenario=spec, **kwargs)


def test_airframe_is_the_cited_250mm_quad():
    p = QuadrotorParams()
    diag = 2 * math.hypot(*p.rotor_positions[0])
    assert diag == pytest.approx(0.25)
    assert p.mass == 0.752 and p.inertia == (0.0025, 0.0021, 0.0043)
    assert p.shape_radius() <= p.agent_radius == 0.2
    # hover needs under a third of the available thrust
    assert p.mass * GRAVITY / (4 * p.max_rotor_thrust) < 0.33


def test_allocation_produces_the_commanded_wrench():
    p = QuadrotorParams()
    a = p.allocation_matrix()
    rate = RateController(p, ControllerGains())
    thrusts = np.array(rate.rotor_thrusts((0.0, 0.0, 0.0), 8.0, (1.0, -0.5, 0.2)))
    wrench = a @ thrusts
    assert wrench[0] == pytest.approx(8.0)
    # torques are J K_rate (omega_des - omega), omega = 0
    expected = np.array(p.inertia) * np.array(ControllerGains().k_rate) * np.array([1.0, -0.5, 0.2])
    np.testing.assert_allclose(wrench[1:], expected, rtol=1e-9, atol=1e-12)
    # positive roll torque comes from the left rotors (y > 0)
    assert a[1, 1] > 0 and a[1, 0] < 0


def test_motor_is_first_order_with_the_published_time_constant():
    p = QuadrotorParams()
    dt = 1 / 240
    m = MotorModel(p, dt)
    target = 4.0  # N per rotor
    n = int(round(p.motor_tau / dt))
    for _ in range(n):
        thrusts, _ = m.step([target] * 4)
    # after one time constant the rotor *speed* has covered 1 - 1/e of the way from 0
    w_target = math.sqrt(target / p.thrust_coeff)
    assert m.omega[0] / w_target == pytest.approx(1 - math.exp(-n * dt / p.motor_tau), rel=1e-9)
    assert m.omega[0] / w_target == pytest.approx(1 - math.exp(-1), abs=0.02)
    # yaw reaction torques cancel for equal rotor thrusts
    assert m.step([target] * 4)[1] == pytest.approx(0.0, abs=1e-12)


def test_hover_for_10_s_drifts_less_than_5_cm():
    env = empty_env()
    try:
        obs, _ = env.reset(seed=0)
        start = obs["state"][POS].copy()
        for _ in range(int(10.0 / env.dt)):
            obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        drift = float(np.linalg.norm(obs["state"][POS] - start))
        assert drift < 0.05, drift
    finally:
        env.close()


def test_hover_after_a_manoeuvre_drifts_less_than_5_cm_in_10_s():
    # from exact trim the drift is 0; this starts the hover from a settled manoeuvre
    # (tilted, rotated, motors off trim), so the controller has to bring it to rest
    env = empty_env()
    try:
        env.reset(seed=0)
        for _ in range(10):
            env.step(np.array([0.5, 0.5, 0.2, 0.3], dtype=np.float32))
        for _ in range(30):
            obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        start = obs["state"][POS].copy()
        for _ in range(int(10.0 / env.dt)):
            obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        assert np.linalg.norm(obs["state"][POS] - start) < 0.05
        assert np.linalg.norm(obs["state"][VEL]) < 0.01
    finally:
        env.close()


def test_thrust_rates_action_hovers_at_zero():
    env = empty_env(action_type="thrust_rates")
    try:
        obs, _ = env.reset(seed=0)
        start = obs["state"][POS].copy()
        for _ in range(20):
            obs, *_ = env.step(np.zeros(4, dtype=np.float32))
        assert np.linalg.norm(obs["state"][POS] - start) < 0.05
        # full collective thrust climbs
        for _ in range(5):
            obs, *_ = env.step(np.array([1.0, 0, 0, 0], dtype=np.float32))
        assert obs["state"][VEL][2] > 1.0
    finally:
        env.close()


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_controller_tracks_a_velocity_step(axis):
    r = record_step(axis, step=1.5, duration=3.0)
    assert r.v[-1] == pytest.approx(1.5, rel=0.02)  # settles on the command
    assert r.v.max() < 1.5 * 1.05  # no significant overshoot
    assert r.v[9] > 0.75 * 1.5  # reaches 75 % within 1 s


def test_yaw_rate_command_turns_the_drone():
    env = empty_env()
    try:
        env.reset(seed=0)
        for _ in range(20):  # 2 s at 0.5 rad/s
            obs, *_ = env.step(np.array([0, 0, 0, 0.5], dtype=np.float32))
        x, y, z, w = obs["state"][QUAT]
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        assert yaw == pytest.approx(1.0, abs=0.1)
    finally:
        env.close()


def test_identified_constants_reproduce_a_step_response_within_10_percent():
    # a fresh step at a different magnitude than the identification (1 m/s)
    responses = [record_step(axis, step=1.5, duration=4.0) for axis in (0, 2)]
    for r in responses:
        assert relative_rms_error(IDENTIFIED, r) < 0.10
        # the model's final value and time to 63 % agree within 10 %
        model = first_order_step(IDENTIFIED, r.u, r.t)
        assert model[-1] == pytest.approx(r.v[-1], rel=0.10)
    refit = fit_first_order(responses)
    assert refit.k == pytest.approx(IDENTIFIED.k, rel=0.10)
    assert refit.tau == pytest.approx(IDENTIFIED.tau, rel=0.10)


def test_first_order_fit_recovers_a_known_model():
    true = ClosedLoopModel(k=0.9, tau=0.3)
    from sh_gym.identify import StepResponse

    t = np.arange(1, 41) * 0.1
    fit = fit_first_order([StepResponse(t=t, u=2.0, v=first_order_step(true, 2.0, t))])
    assert fit.k == pytest.approx(0.9, rel=1e-4) and fit.tau == pytest.approx(0.3, rel=1e-4)


def test_closed_loop_is_identified_for_the_envs_own_gains_and_cached():
    import dataclasses

    from sh_gym.identify import closed_loop_for

    env = empty_env()
    try:
        default = env.closed_loop
    finally:
        env.close()
    assert (default.k, default.tau) == (IDENTIFIED.k, IDENTIFIED.tau)
    assert default.limits.max_tilt == ControllerGains().max_tilt
    # a stiffer velocity loop is a faster first-order lag; a softer one is slower
    fast = dataclasses.replace(ControllerGains(), k_vel=4.0)
    slow = dataclasses.replace(ControllerGains(), k_vel=1.5, max_tilt=0.4)
    m_fast = closed_loop_for(QuadrotorParams(), fast, 240.0, 10.0)
    m_slow = closed_loop_for(QuadrotorParams(), slow, 240.0, 10.0)
    assert m_fast.tau < IDENTIFIED.tau - 0.1 < IDENTIFIED.tau + 0.1 < m_slow.tau
    assert m_slow.limits.max_tilt == 0.4
    assert closed_loop_for(QuadrotorParams(), fast, 240.0, 10.0) == m_fast  # cached
    env = empty_env(gains=slow)
    try:
        env.reset(seed=0)
        assert env.closed_loop == m_slow
        assert env.planner_interface().closed_loop == m_slow
    finally:
        env.close()
