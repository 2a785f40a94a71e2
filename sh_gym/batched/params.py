"""Airframe, controller and timing constants packed into flat float64 arrays for the kernels.

The kernels in `sh_gym.batched.dynamics` read one `(NP,)` float64 vector `prm`; the
named indices below say what each entry is (SI units, body frame x forward, y left,
z up). They are built from the same `QuadrotorParams` and `ControllerGains` the
PyBullet env uses, so both backends fly the same drone.
"""

from __future__ import annotations

import math

import numpy as np

from sh_gym.sim.controller import ControllerGains
from sh_gym.sim.quadrotor import GRAVITY, QuadrotorParams

# named entries of the parameter vector
MASS = 0
JX, JY, JZ = 1, 2, 3
C_T = 4  # thrust coefficient (N s^2 / rad^2)
KAPPA = 5  # rotor torque-to-thrust ratio (m)
ALPHA = 6  # motor discretisation 1 - exp(-dt / tau)
T_MAX = 7  # per-rotor thrust limit (N)
DRAG_X, DRAG_Y, DRAG_Z = 8, 9, 10  # linear drag (N s / m), body axes
K_VEL = 11
KATT_X, KATT_Y, KATT_Z = 12, 13, 14
KRATE_X, KRATE_Y, KRATE_Z = 15, 16, 17
TAN_TILT = 18
MAX_CLIMB = 19
MAX_DESCENT = 20
RATE_X, RATE_Y, RATE_Z = 21, 22, 23
DT = 24  # physics step (s)
G = 25  # gravity (m/s^2)
HOVER_OMEGA = 26  # rotor speed in hover (rad/s)
DISK_H = 27  # rotor disk centre height above the CoM (m)
PROP_R = 28  # propeller radius (m)
DISK_HH = 29  # half thickness of the rotor-disk collision cylinder (m)
BODY_HX, BODY_HY, BODY_HZ = 30, 31, 32  # central body box half extents (m)
SHAPE_R = 33  # radius of the CoM-centred ball enclosing the collision shape (m)
CONTACT_MARGIN = 34  # an obstacle contact is a distance <= this (m); 0: PyBullet's rule
NP = 35

# rotor-disk collision cylinders are 0.01 m long in `sh_gym.sim.world` (lengths=[0.01])
DISK_LENGTH = 0.01


def pack(
    params: QuadrotorParams,
    gains: ControllerGains,
    physics_hz: float,
    contact_margin: float = 0.0,
):
    """(prm (NP,), rotors (4, 3) [x, y, spin], mixer (4, 4)) float64 arrays for the kernels.

    contact_margin: m, >= 0; see `sh_gym.batched.vector_env.DroneNavVectorEnv`.
    """
    if not (math.isfinite(contact_margin) and contact_margin >= 0.0):
        raise ValueError(f"contact_margin must be a finite distance >= 0 m, got {contact_margin!r}")
    dt = 1.0 / float(physics_hz)
    p = np.zeros(NP)
    p[MASS] = params.mass
    p[JX], p[JY], p[JZ] = params.inertia
    p[C_T] = params.thrust_coeff
    p[KAPPA] = params.torque_ratio
    p[ALPHA] = 1.0 - math.exp(-dt / params.motor_tau)
    p[T_MAX] = params.max_rotor_thrust
    p[DRAG_X], p[DRAG_Y], p[DRAG_Z] = params.drag_coeff
    p[K_VEL] = gains.k_vel
    p[KATT_X], p[KATT_Y], p[KATT_Z] = gains.k_att
    p[KRATE_X], p[KRATE_Y], p[KRATE_Z] = gains.k_rate
    p[TAN_TILT] = math.tan(gains.max_tilt)
    p[MAX_CLIMB] = gains.max_climb_accel
    p[MAX_DESCENT] = gains.max_descent_accel
    p[RATE_X], p[RATE_Y], p[RATE_Z] = gains.max_rate
    p[DT] = dt
    p[G] = GRAVITY
    p[HOVER_OMEGA] = math.sqrt(params.hover_thrust / params.thrust_coeff)
    p[DISK_H] = params.rotor_disk_height()
    p[PROP_R] = params.prop_radius
    p[DISK_HH] = 0.5 * DISK_LENGTH
    p[BODY_HX], p[BODY_HY], p[BODY_HZ] = params.body_half_extents
    p[SHAPE_R] = params.shape_radius() + 0.5 * DISK_LENGTH
    p[CONTACT_MARGIN] = float(contact_margin)
    rotors = np.array(
        [(x, y, s) for (x, y), s in zip(params.rotor_positions, params.rotor_spin, strict=True)],
        dtype=float,
    )
    mixer = np.ascontiguousarray(np.linalg.inv(params.allocation_matrix()))
    return p, rotors, mixer
