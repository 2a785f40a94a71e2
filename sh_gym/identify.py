"""Closed-loop identification of the velocity controller: v_dot = (k u - v) / tau.

The env's default action is a velocity command u (m/s, world frame). The cascaded
controller tracks it approximately like a first-order lag per axis; the MPC
planners model it as exactly that. This module measures the response and fits
`k` (dimensionless) and `tau` (s) by least squares.

Procedure (`identify()`): in an obstacle-free scenario, from hover, hold a
velocity step of `step` m/s along world x, y and z in turn (one episode each),
record the velocity every decision step (10 Hz by default) for `duration` s and
fit v(t) = k u (1 - exp(-t / tau)) to all three axes pooled (one model for every
axis, as the planners use). Run `python -m sh_gym.identify` to reproduce the
constants below.

`IDENTIFIED` holds the result for the default configuration, stored as constants so
the default env does not identify at start-up. Identified on 2026-12-13 with the
default airframe (`QuadrotorParams()`), gains (`ControllerGains()`), 240 Hz physics,
10 Hz decisions, step 1.0 m/s, duration 4.0 s. `tests/test_dynamics.py` checks that
the constants reproduce a fresh step response within 10 %. Any other configuration
(airframe, gains, physics or decision rate) is identified the first time an env asks
for it (`closed_loop_for`, about 0.3 s) and cached for the process.

The 1 m/s step keeps the controller inside its acceleration envelope (initial
acceleration k_vel * 1 m/s = 2.5 m/s^2, the tilt cap is about 6.7 m/s^2), where the
first-order model holds; `acceleration_limits` states that envelope so the planners
can keep their plans inside it (`planners.mpc.acceleration`).

This module imports `sh_gym.envs` only inside `record_step`, at call time, so that
importing it never imports the env package.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from sh_gym.contract import IDENTIFIED, VEL, AccelerationLimits, ClosedLoopModel

__all__ = [
    "IDENTIFIED",
    "IDENTIFIED_DECISION_HZ",
    "IDENTIFIED_PHYSICS_HZ",
    "StepResponse",
    "acceleration_limits",
    "closed_loop_for",
    "first_order_step",
    "fit_first_order",
    "identify",
    "record_step",
    "relative_rms_error",
]

# The configuration `IDENTIFIED` was measured with (physics and decision rates in Hz).
IDENTIFIED_PHYSICS_HZ = 240.0
IDENTIFIED_DECISION_HZ = 10.0


@dataclass(frozen=True)
class StepResponse:
    """A recorded velocity step: times (s) after the step, commanded step (m/s), velocities."""

    t: np.ndarray
    u: float
    v: np.ndarray


def first_order_step(model: ClosedLoopModel, u: float, t: np.ndarray) -> np.ndarray:
    """Velocity (m/s) of v_dot = (k u - v) / tau from rest at times `t` (s)."""
    return model.k * u * (1.0 - np.exp(-np.asarray(t, dtype=float) / model.tau))


def record_step(axis: int, step: float = 1.0, duration: float = 4.0, **env_kwargs) -> StepResponse:
    """Fly one velocity step along world axis `axis` (0, 1, 2) from hover in an empty scene."""
    from sh_gym.envs import DroneNavEnv
    from sh_gym.scenarios.types import ScenarioSpec

    spec = ScenarioSpec(
        name="identification",
        start_position=(0.0, 0.0, 20.0),
        goal_position=(90.0, 90.0, 90.0),
        bounds_min=(-100.0, -100.0, 0.0),
        bounds_max=(100.0, 100.0, 100.0),
        goal_tolerance=0.01,
        time_limit=duration + 1.0,
    )
    env = DroneNavEnv(scenario=spec, **env_kwargs)
    try:
        env.reset(seed=0)
        v_cmd = np.zeros(3)
        v_cmd[axis] = step
        action = env.action_scaling.to_action(v_cmd)
        n = int(round(duration / env.dt))
        vel = np.empty(n)
        for i in range(n):
            obs, *_ = env.step(action)
            vel[i] = obs["state"][VEL][axis]
        t = env.dt * np.arange(1, n + 1)
    finally:
        env.close()
    return StepResponse(t=t, u=float(step), v=vel)


def fit_first_order(responses: list[StepResponse]) -> ClosedLoopModel:
    """Least-squares fit of one (k, tau) to all the step responses."""
    from scipy.optimize import least_squares

    def residual(x: np.ndarray) -> np.ndarray:
        m = ClosedLoopModel(k=float(x[0]), tau=float(x[1]))
        return np.concatenate([first_order_step(m, r.u, r.t) - r.v for r in responses])

    sol = least_squares(residual, x0=[1.0, 0.3], bounds=([1e-3, 1e-3], [10.0, 10.0]))
    return ClosedLoopModel(k=float(sol.x[0]), tau=float(sol.x[1]))


def identify(step: float = 1.0, duration: float = 4.0, **env_kwargs) -> ClosedLoopModel:
    """Record steps along x, y and z and fit one first-order model (see module docstring)."""
    return fit_first_order([record_step(a, step, duration, **env_kwargs) for a in range(3)])


def acceleration_limits(gains: Any, gravity: float = 9.81) -> AccelerationLimits:
    """The controller's acceleration envelope from its gains (`ControllerGains`)."""
    return AccelerationLimits(
        max_tilt=float(gains.max_tilt),
        max_climb_accel=float(gains.max_climb_accel),
        max_descent_accel=float(gains.max_descent_accel),
        gravity=float(gravity),
    )


@functools.lru_cache(maxsize=32)
def _identified(airframe: Any, gains: Any, physics_hz: float, decision_hz: float):
    return identify(airframe=airframe, gains=gains, physics_hz=physics_hz, decision_hz=decision_hz)


def closed_loop_for(
    airframe: Any, gains: Any, physics_hz: float, decision_hz: float
) -> ClosedLoopModel:
    """The closed-loop model of an env with this airframe (`QuadrotorParams`), controller
    gains (`ControllerGains`), physics rate and decision rate (Hz), with its acceleration
    envelope. The default configuration returns the stored `IDENTIFIED`; any other is
    identified once (three velocity steps in PyBullet) and cached for the process."""
    from sh_gym.sim.controller import ControllerGains
    from sh_gym.sim.quadrotor import GRAVITY, QuadrotorParams

    limits = acceleration_limits(gains, GRAVITY)
    default = (
        airframe == QuadrotorParams()
        and gains == ControllerGains()
        and float(physics_hz) == IDENTIFIED_PHYSICS_HZ
        and float(decision_hz) == IDENTIFIED_DECISION_HZ
    )
    base = (
        IDENTIFIED
        if default
        else _identified(airframe, gains, float(physics_hz), float(decision_hz))
    )
    return dataclasses.replace(base, limits=limits)


def relative_rms_error(model: ClosedLoopModel, response: StepResponse) -> float:
    """RMS of (model - measured velocity) over the response, divided by |step|."""
    err = first_order_step(model, response.u, response.t) - response.v
    return float(np.sqrt(np.mean(err**2)) / abs(response.u))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, default=1.0, help="velocity step (m/s)")
    parser.add_argument("--duration", type=float, default=4.0, help="record time (s)")
    args = parser.parse_args(argv)
    responses = [record_step(a, args.step, args.duration) for a in range(3)]
    model = fit_first_order(responses)
    print(f"identified: k = {model.k:.4f}, tau = {model.tau:.4f} s")
    for axis, r in zip("xyz", responses, strict=True):
        print(
            f"  axis {axis}: relative RMS error {relative_rms_error(model, r):.3f}, "
            f"max {np.max(np.abs(first_order_step(model, r.u, r.t) - r.v)) / r.u:.3f}"
        )
    print(f"stored:     k = {IDENTIFIED.k:.4f}, tau = {IDENTIFIED.tau:.4f} s")


if __name__ == "__main__":
    main()
